//! `rpar compare`: candidate robots on the user's own painted task, and (`--place`) where to
//! bolt one robot. Both run in this process on one work-stealing pool (`rpar_run::compare`,
//! `rpar_run::place`); this verb reads the arguments, prints each finished candidate or cell on
//! stderr, and prints the report.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use clap::Args;
use rpar_core::job::JobControl;
use rpar_run::Tally;
use rpar_run::compare::{CompareSpec, read_scene, task_in_tool_poses, with_robot};
use rpar_run::place::Grid;
use rpar_scene::PoseSpec;

use crate::CliError;
use crate::args::{parse_list, print_json};

/// Arguments of `rpar compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The scene whose CFV, tasks and curves the candidates run.
    pub scene: PathBuf,
    /// Candidate robots, comma separated: built-in names (`rpar robots`) or robot files (a
    /// `.urdf`, a DH or URDF-wrapping `.ron`).
    #[arg(long, value_delimiter = ',', required = true)]
    pub robots: Vec<String>,
    /// The tip link of URDF candidates (default: `tool0`, else the deepest link).
    #[arg(long)]
    pub tip: Option<String>,
    /// Where every candidate stands instead of the scene's mount: `x,y,z,yaw_deg` (m, degrees).
    #[arg(long, allow_hyphen_values = true)]
    pub mount: Option<String>,
    /// Output folder: `compare.json`, `compare.md`, `compare.png` and a `rpar run` folder per
    /// candidate.
    #[arg(long)]
    pub out: PathBuf,
    /// Threads the candidates (or cells) and their plans share (0: `RPAR_THREADS`, or one per
    /// core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Search base placements of the one robot given inside this rectangle of B:
    /// `x0,y0,x1,y1[,step[,yaw_step_deg]]` (m, degrees; defaults 0.1 m and 90°). Writes
    /// `placement.json`, `placement.png` and the best placement as `best.ron`.
    #[arg(long, allow_hyphen_values = true)]
    pub place: Option<String>,
}

/// Runs `rpar compare`.
pub fn run(a: CompareArgs) -> Result<(), CliError> {
    let mount = a
        .mount
        .as_deref()
        .map(|m| {
            parse_list("--mount", m, 4).map(|v| PoseSpec {
                xyz: [v[0], v[1], v[2]],
                rpy_deg: [0.0, 0.0, v[3]],
            })
        })
        .transpose()?;
    if a.robots.iter().any(|r| r.trim().is_empty()) {
        return Err(CliError::bad_input("--robots: an empty robot name"));
    }
    let grid = a.place.as_deref().map(Grid::parse).transpose()?;
    if grid.is_some() && a.robots.len() != 1 {
        return Err(CliError::bad_input(
            "--place searches the placements of one robot: give one in --robots",
        ));
    }
    let scene = read_scene(&a.scene)?;
    std::fs::create_dir_all(&a.out).map_err(|e| CliError::write(&a.out, e))?;
    let pool = rpar_run::pool(a.jobs)?;
    let tally = Tally::with_log(|line| eprintln!("rpar compare: {line}"));
    let never = AtomicBool::new(false);
    let control = JobControl {
        cancel: Some(&never),
        progress: None,
    };
    let name = a.scene.display().to_string();
    if let Some(grid) = grid {
        let robot_name = a.robots[0].trim();
        let base = task_in_tool_poses(&scene);
        let (file, robot) = with_robot(robot_name, a.tip.as_deref(), &base, None);
        let robot = robot?;
        let report = pool.install(|| {
            rpar_run::place::search(
                &robot, robot_name, &scene, &file, &grid, &a.out, &tally, &control,
            )
        })?;
        print_json(&report)?;
        if report.best.is_none() {
            return Err(CliError::no_solution(format!(
                "no placement in the rectangle lets {robot_name} do every task (see placement.json)"
            )));
        }
        return Ok(());
    }
    let spec = CompareSpec {
        robots: a.robots.iter().map(|r| r.trim().to_string()).collect(),
        tip: a.tip.clone(),
        mount,
        out: a.out.clone(),
    };
    let report =
        pool.install(|| rpar_run::compare::compare(&name, &scene, &spec, &tally, &control))?;
    print_json(&report)?;
    if report.best.is_none() {
        return Err(CliError::no_solution(
            "no candidate robot does every task of the scene (see compare.md)",
        ));
    }
    Ok(())
}
