//! `rpar run SCENE --out DIR`: a scripted session, headless, in this process: the scene's
//! Class I tasks planned and its Class II curves learned and followed by the runner
//! (`rpar_run::run`, the planner and learner the window's jobs call), then the results written:
//! timed paths, joint-profile plots, robot programs, the CFV as PLY, and a report with every
//! expectation's outcome.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use clap::Args;
use rpar_core::job::{JobControl, Progress};
use rpar_scene::Scene;

use crate::CliError;

/// Arguments of `rpar run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `rpar run`.
pub fn run(a: RunArgs) -> Result<(), CliError> {
    let t0 = Instant::now();
    let scene = Scene::load(&a.scene)?;
    // On a terminal, the latest progress of any job on one line.
    let tty = std::io::stderr().is_terminal();
    let show = |p: &Progress| {
        eprint!(
            "\r\x1b[2Krpar run: {} {} it, best {:.3}",
            p.phase, p.iteration, p.best
        );
    };
    let never = AtomicBool::new(false);
    let control = JobControl {
        cancel: Some(&never),
        progress: tty.then_some(&show as &(dyn Fn(&Progress) + Sync)),
    };
    let runs = rpar_run::run::run_scene(&scene, &control);
    if tty {
        eprintln!();
    }
    let name = a.scene.display().to_string();
    let report = rpar_run::run::write_run(&a.out, &name, &scene, &runs, t0)?;
    eprintln!(
        "rpar run: {} task(s), {} curve(s), {} file(s) in {}, expectations {} ({:.1} s)",
        scene.tasks.len(),
        scene.curves.len(),
        report.files.len() + 1,
        a.out.display(),
        if report.all_expectations_hold {
            "hold"
        } else {
            "FAIL"
        },
        t0.elapsed().as_secs_f64()
    );
    if report.all_expectations_hold {
        return Ok(());
    }
    let failed: Vec<String> = report
        .expectations
        .iter()
        .filter(|c| !c.ok)
        .map(|c| {
            format!(
                "{} (got {})",
                serde_json::to_string(&c.expect).unwrap_or_default(),
                serde_json::to_string(&c.got).unwrap_or_default()
            )
        })
        .collect();
    Err(CliError::no_solution(format!(
        "expectations failed: {}",
        failed.join("; ")
    )))
}
