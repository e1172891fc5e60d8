//! Writing a joint path out: the timed path as CSV, the robot programs (generic JSON, ABB RAPID,
//! KUKA KRL) and the joint-profile plot. Used by `rpar run` and by the window's export button.

use std::path::Path;

use rpar_core::io::{format_csv, write_atomic};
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

/// Writes `name` into `dir` atomically and records it in `written`.
pub fn write(
    dir: &Path,
    name: &str,
    bytes: &[u8],
    written: &mut Vec<String>,
) -> Result<(), String> {
    let p = dir.join(name);
    write_atomic(&p, bytes).map_err(|e| format!("{}: {e}", p.display()))?;
    written.push(name.to_string());
    Ok(())
}

/// The columns of a path CSV: time (s) and joints (rad).
pub const PATH_COLUMNS: [&str; 7] = ["t", "q1", "q2", "q3", "q4", "q5", "q6"];

/// A timed path as CSV.
pub fn path_csv(t: &[f64], q: &[rpar_core::Joints]) -> String {
    let rows = t.iter().zip(q).map(|(t, q)| {
        let mut r = vec![*t];
        r.extend(q.iter());
        r
    });
    format_csv(&PATH_COLUMNS, rows)
}

/// Writes `path_NAME.csv`, `NAME.json`, `NAME.mod`, `NAME.src`, `NAME.dat` and
/// `joints_NAME.png` into `dir`.
pub fn write_path_files(
    dir: &Path,
    f: &PathFiles,
    written: &mut Vec<String>,
) -> Result<(), String> {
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
    let e = |x: rpar_core::program::ProgramError| x.to_string();
    write(
        dir,
        &format!("{}.json", f.name),
        to_json(&program).map_err(e)?.as_bytes(),
        written,
    )?;
    write(
        dir,
        &format!("{}.mod", f.name),
        to_rapid(&program).map_err(e)?.as_bytes(),
        written,
    )?;
    let (src, dat) = to_krl(&program).map_err(e)?;
    write(dir, &format!("{}.src", f.name), src.as_bytes(), written)?;
    write(dir, &format!("{}.dat", f.name), dat.as_bytes(), written)?;
    match crate::plot::joint_profiles(&f.title, f.robot, f.t, f.q) {
        Ok(png) => write(dir, &format!("joints_{}.png", f.name), &png, written)?,
        Err(err) => eprintln!("rpar: joints_{}.png not drawn: {err}", f.name),
    }
    Ok(())
}
