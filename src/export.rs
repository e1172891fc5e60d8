//! Writing a joint path out: the timed path as CSV, the robot programs (generic JSON, ABB RAPID,
//! KUKA KRL) and the joint-profile plot. Used by `rpar run` and by the window's export button.

use std::path::Path;

use rpar_core::io::{path_csv, write_atomic};
use rpar_core::program::{ProgramPath, to_json, to_krl, to_rapid};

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

/// Writes `path_NAME.csv`, `NAME.json`, `joints_NAME.png` and, for six-axis rotary robots,
/// `NAME.mod`, `NAME.src` and `NAME.dat` into `dir`.
pub fn write_path_files(
    dir: &Path,
    f: &PathFiles,
    written: &mut Vec<String>,
) -> Result<(), ExportError> {
    write(
        dir,
        &format!("path_{}.csv", f.name),
        path_csv(f.t, f.q).as_bytes(),
        written,
    )?;
    let program = ProgramPath {
        name: f.name,
        robot: f.robot,
        waypoints: f.waypoints,
        times: f.times,
        comment: f.source,
    };
    write(
        dir,
        &format!("{}.json", f.name),
        to_json(&program)?.as_bytes(),
        written,
    )?;
    // The vendor programs the robot can be expressed in; the others are skipped with the reason.
    match program.six_revolute("ABB RAPID") {
        Ok(()) => write(
            dir,
            &format!("{}.mod", f.name),
            to_rapid(&program)?.as_bytes(),
            written,
        )?,
        Err(e) => eprintln!("rpar: {}.mod not written: {e}", f.name),
    }
    match program.six_revolute("KUKA KRL") {
        Ok(()) => {
            let (src, dat) = to_krl(&program)?;
            write(dir, &format!("{}.src", f.name), src.as_bytes(), written)?;
            write(dir, &format!("{}.dat", f.name), dat.as_bytes(), written)?;
        }
        Err(e) => eprintln!("rpar: {}.src and .dat not written: {e}", f.name),
    }
    match crate::plot::joint_profiles(&f.title, f.robot, f.t, f.q) {
        Ok(png) => write(dir, &format!("joints_{}.png", f.name), &png, written)?,
        Err(err) => eprintln!("rpar: joints_{}.png not drawn: {err}", f.name),
    }
    Ok(())
}
