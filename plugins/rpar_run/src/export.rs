//! Writing a joint path out: the timed path as CSV, the robot programs (generic JSON, ROS 2 and
//! MoveIt YAML, and the controller languages the robot's maker uses: ABB RAPID, KUKA KRL,
//! URScript, Fanuc TP) and the joint-profile plot. Used by `rpar run` and by the window's export
//! button.

use std::path::Path;

use rpar_core::io::{path_csv, write_atomic};
use rpar_core::program::blend::{DEFAULT_MAX_BLEND, blend_radii};
use rpar_core::program::{Format, ProgramOptions, ProgramPath};
use rpar_core::validity::{CheckSettings, Validator};

/// What a joint path writes: the timed path, and the programs over `waypoints` reached at
/// `times`.
pub struct PathFiles<'a> {
    /// Base name of the files.
    pub name: &'a str,
    /// Plot title.
    pub title: String,
    /// The robot.
    pub robot: &'a rpar_core::RobotModel,
    /// Sample times (s).
    pub t: &'a [f64],
    /// Joints at each sample (rad).
    pub q: &'a [rpar_core::Joints],
    /// Program waypoints.
    pub waypoints: &'a [rpar_core::Joints],
    /// Times the waypoints are reached (s).
    pub times: &'a [f64],
    /// Waypoints where the robot must stop (the task's intermediate goals).
    pub stops: &'a [usize],
    /// The CFV the path was planned in: the programs blend only where a cut corner stays
    /// inside it, and not at all without one.
    pub cfv: Option<&'a rpar_core::cfv::Cfv>,
    /// Where the path came from, for the programs' comments.
    pub source: &'a str,
}

/// Why a path's files could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The robot program cannot express the path or the robot.
    #[error(transparent)]
    Program(#[from] rpar_core::program::ProgramError),
}

/// Writes `name` into `dir` atomically and records it in `written`.
pub fn write(
    dir: &Path,
    name: &str,
    bytes: &[u8],
    written: &mut Vec<String>,
) -> Result<(), ExportError> {
    let path = dir.join(name);
    write_atomic(&path, bytes).map_err(|source| ExportError::Write { path, source })?;
    written.push(name.to_string());
    Ok(())
}

/// Writes `path_NAME.csv`, `joints_NAME.png` and every program format the robot gets
/// ([`Format::for_robot`]: `NAME.json`, `NAME.ros2.yaml`, `NAME.moveit.yaml`, and `NAME.mod`,
/// `NAME.src`/`.dat`, `NAME.script` or `NAME.ls`) into `dir`. Every program is rendered before
/// the first is written. Returns the waypoints that must be fine points although the task does
/// not stop there: where no blend radius keeps the cut corner inside the CFV (empty without a
/// CFV, when every waypoint is a fine point by choice).
pub fn write_path_files(
    dir: &Path,
    f: &PathFiles,
    written: &mut Vec<String>,
) -> Result<Vec<usize>, ExportError> {
    let blends = match f.cfv {
        Some(cfv) if !cfv.is_empty() => {
            let v = Validator::new(f.robot, cfv, &[], CheckSettings::default());
            blend_radii(&v, f.waypoints, f.stops, DEFAULT_MAX_BLEND)
        }
        _ => Vec::new(),
    };
    let forced: Vec<usize> = blends
        .iter()
        .enumerate()
        .filter(|&(i, r)| *r <= 0.0 && i > 0 && i + 1 < f.waypoints.len() && !f.stops.contains(&i))
        .map(|(i, _)| i)
        .collect();
    let program = ProgramPath {
        name: f.name,
        robot: f.robot,
        waypoints: f.waypoints,
        times: f.times,
        comment: f.source,
        stops: f.stops,
        blends: &blends,
    };
    let options = ProgramOptions::default();
    let mut files = Vec::new();
    for format in Format::for_robot(f.robot) {
        if format == Format::Csv {
            // The timed path below is the CSV.
            continue;
        }
        for (suffix, text) in format.render(&program, &options)? {
            files.push((format!("{}{suffix}", f.name), text));
        }
    }
    for format in Format::ALL {
        if let Err(e) = format.can_express(f.robot) {
            eprintln!("rpar: no {} program for {}: {e}", format.title(), f.name);
        }
    }
    write(
        dir,
        &format!("path_{}.csv", f.name),
        path_csv(f.t, f.q).as_bytes(),
        written,
    )?;
    for (name, text) in &files {
        write(dir, name, text.as_bytes(), written)?;
    }
    match crate::plot::joint_profiles(&f.title, f.robot, f.t, f.q) {
        Ok(png) => write(dir, &format!("joints_{}.png", f.name), &png, written)?,
        Err(err) => eprintln!("rpar: joints_{}.png not drawn: {err}", f.name),
    }
    Ok(forced)
}
