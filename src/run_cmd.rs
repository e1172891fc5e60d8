//! `rpar run SCENE --out DIR`: a scripted session, headless, through the same Bevy plugins and
//! schedules as the window: the scene's CFV and Class I tasks go into the app, each task runs as
//! a plan job, and the results are written: timed paths, joint-profile plots, robot programs,
//! the CFV as PLY, and a report with every expectation's outcome.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use clap::Args;
use nalgebra::Vector3;
use rpar::app::{self, Mode};
use rpar::export::{PathFiles, write_path_files};
use rpar::scene::{Expectation, Scene};
use rpar_cfv::CfvVolume;
use rpar_core::curve::synth::metrics;
use rpar_core::follow::{FollowSettings, default_curve_t_tool};
use rpar_core::io::format_csv;
use rpar_curves::{CurveFailed, FollowRequest, FollowedPath, LearnRequest, LearnedPath};
use rpar_planner::{JobProgress, PlanFailed, PlanRequest, PlannedPath};
use serde_json::{Value, json};

use crate::{CliError, EXIT_NO_SOLUTION};

/// Arguments of `rpar run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

fn write(dir: &Path, name: &str, bytes: &[u8], written: &mut Vec<String>) -> Result<(), CliError> {
    rpar::export::write(dir, name, bytes, written).map_err(CliError::bad_input)
}

/// One task's outcome.
enum Outcome {
    Found(Box<PlannedPath>),
    Failed(Box<PlanFailed>),
}

/// Runs `rpar run`.
pub fn run(a: RunArgs) -> Result<(), CliError> {
    let t0 = Instant::now();
    let scene = Scene::load(&a.scene)?;
    let mut app = app::build(&scene, Mode::Headless);
    // Scripted runs take their configurations from the scene, not from a camera.
    app.world_mut()
        .remove_resource::<rpar_camera::CameraSettings>();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(
        std::time::Duration::from_secs_f64(1.0 / 30.0),
    ));
    app.insert_resource(CfvVolume(scene.cfv.clone()));
    app.finish();
    app.cleanup();
    app.update();
    let entities: Vec<(String, Entity)> = scene
        .tasks
        .iter()
        .map(|(spec, qs)| {
            let e = app
                .world_mut()
                .spawn(PlanRequest {
                    name: spec.name.clone(),
                    configurations: qs.clone(),
                    settings: spec.settings.clone(),
                })
                .id();
            (spec.name.clone(), e)
        })
        .collect();
    let curve_entities: Vec<(String, Entity, bool)> = scene
        .curves
        .iter()
        .map(|(spec, demos, _)| {
            let mut ec = app.world_mut().spawn(LearnRequest {
                name: spec.name.clone(),
                demos: demos.clone(),
                polyline: (!spec.polyline.is_empty())
                    .then(|| spec.polyline.iter().map(|p| Vector3::from(*p)).collect()),
                settings: spec.learner.clone().unwrap_or_default(),
            });
            if let Some(f) = &spec.follow {
                ec.insert(FollowRequest {
                    probe_tip: Vector3::from(f.start_tip),
                    curve_t_tool: f
                        .tool
                        .map_or_else(|| default_curve_t_tool(&scene.robot), |t| t.pose()),
                    spacing: f.spacing,
                    settings: FollowSettings {
                        speed: f.speed,
                        ..FollowSettings::default()
                    },
                });
            }
            (spec.name.clone(), ec.id(), spec.follow.is_some())
        })
        .collect();
    let curve_done = |app: &App| {
        curve_entities.iter().all(|(_, e, follows)| {
            let w = app.world();
            w.get::<CurveFailed>(*e).is_some()
                || (w.get::<LearnedPath>(*e).is_some()
                    && (!follows || w.get::<FollowedPath>(*e).is_some()))
        })
    };
    let tty = std::io::stderr().is_terminal();
    let mut outcomes: Vec<Option<Outcome>> = entities.iter().map(|_| None).collect();
    while outcomes.iter().any(Option::is_none) || !curve_done(&app) {
        app.update();
        let world = app.world();
        let mut line = String::new();
        for (name, e, _) in &curve_entities {
            if let Some(p) = world.get::<JobProgress>(*e)
                && world.get::<CurveFailed>(*e).is_none()
            {
                line += &format!(" {name}: {} {}", p.phase, p.iteration);
            }
        }
        for (i, (name, e)) in entities.iter().enumerate() {
            if outcomes[i].is_some() {
                continue;
            }
            if let Some(p) = world.get::<PlannedPath>(*e) {
                outcomes[i] = Some(Outcome::Found(Box::new(p.clone())));
                line += &format!(" {name}: found");
            } else if let Some(f) = world.get::<PlanFailed>(*e) {
                outcomes[i] = Some(Outcome::Failed(Box::new(f.clone())));
                line += &format!(" {name}: no path");
            } else if let Some(p) = world.get::<JobProgress>(*e) {
                line += &format!(
                    " {name}: {} it, best {:.3} rad, {:.1} s",
                    p.iteration, p.best, p.elapsed
                );
            }
        }
        if tty {
            eprint!("\r\x1b[2Krpar run:{line}");
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    if tty {
        eprintln!();
    }

    std::fs::create_dir_all(&a.out)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", a.out.display())))?;
    let mut written = Vec::new();
    let mut task_reports = Vec::new();
    let source = format!("scene {}", a.scene.display());
    for ((spec, qs), outcome) in scene.tasks.iter().zip(outcomes.iter().flatten()) {
        match outcome {
            Outcome::Found(p) => {
                let plan = &p.plan;
                write_path_files(
                    &a.out,
                    &PathFiles {
                        name: &spec.name,
                        title: format!("{} — {} ({})", spec.name, p.robot.title, plan.planner),
                        robot: &p.robot,
                        t: &plan.timed.t,
                        q: &plan.timed.q,
                        waypoints: &plan.waypoints,
                        times: &plan.timed.waypoint_times,
                        source: &source,
                    },
                    &mut written,
                )
                .map_err(CliError::bad_input)?;
                task_reports.push(json!({
                    "name": spec.name,
                    "status": "found",
                    "planner": plan.planner,
                    "configurations_deg": qs.iter().map(|q| q.iter().map(|v| v.to_degrees()).collect::<Vec<_>>()).collect::<Vec<_>>(),
                    "iterations": plan.legs.iter().map(|l| l.stats.iterations).sum::<usize>(),
                    "validity_checks": plan.legs.iter().map(|l| l.stats.validity_checks).sum::<u64>(),
                    "planning_ms": plan.legs.iter().map(|l| l.stats.planning_ms).sum::<f64>(),
                    "waypoints": plan.waypoints.len(),
                    "joint_path_length": plan.joint_path_length,
                    "duration_s": plan.timed.duration,
                    "effort": plan.effort,
                    "cost": plan.cost,
                }));
            }
            Outcome::Failed(f) => {
                task_reports.push(json!({
                    "name": spec.name,
                    "status": "no_path",
                    "failed_leg": f.leg,
                    "message": f.error.to_string(),
                    "error": serde_json::to_value(&f.error).unwrap_or(Value::Null),
                }));
            }
        }
    }
    let mut curve_reports = Vec::new();
    for (spec, _, truth) in &scene.curves {
        let Some((_, e, _)) = curve_entities.iter().find(|(n, _, _)| *n == spec.name) else {
            continue;
        };
        let world = app.world();
        let mut r = json!({"name": spec.name});
        if let Some(f) = world.get::<CurveFailed>(*e) {
            r["status"] = json!("failed");
            r["message"] = json!(match f {
                CurveFailed::Learn(x) => format!("learning: {x}"),
                CurveFailed::Follow(x) => format!("following: {x}"),
            });
        }
        if let Some(l) = world.get::<LearnedPath>(*e) {
            let samples = l.curve.resample_arc_length(0.002);
            let csv = format_csv(
                &["t", "x", "y", "z", "sx", "sy", "sz"],
                samples
                    .iter()
                    .map(|s| vec![s.t, s.p.x, s.p.y, s.p.z, s.sd.x, s.sd.y, s.sd.z]),
            );
            write(
                &a.out,
                &format!("curve_{}.csv", spec.name),
                csv.as_bytes(),
                &mut written,
            )?;
            r["learned"] = serde_json::to_value(&l.report)?;
            r["length"] = json!(l.curve.length());
            if let Some(t) = truth {
                let pts: Vec<Vector3<f64>> = samples.iter().map(|s| s.p).collect();
                let m = metrics(&pts, t);
                r["orthogonal_error"] =
                    json!({"rms": m.rms, "max": m.max, "end_gaps": [m.end_gaps.0, m.end_gaps.1]});
            }
            if r.get("status").is_none() {
                r["status"] = json!("learned");
            }
        }
        if let Some(fp) = world.get::<FollowedPath>(*e) {
            let o = &fp.outcome;
            write_path_files(
                &a.out,
                &PathFiles {
                    name: &spec.name,
                    title: format!(
                        "{} — following the learned curve ({})",
                        spec.name, fp.robot.title
                    ),
                    robot: &fp.robot,
                    t: &o.t,
                    q: &o.q,
                    waypoints: &o.q,
                    times: &o.t,
                    source: &source,
                },
                &mut written,
            )
            .map_err(CliError::bad_input)?;
            r["follow"] = json!({
                "status": "found",
                "samples": o.q.len(),
                "roll_deg": o.roll.to_degrees(),
                "duration_s": o.t.last(),
                "first_failure_at_roll_0": o.attempts.first().and_then(|x| x.failure.clone()),
            });
        }
        curve_reports.push(r);
    }
    if !scene.cfv.is_empty() {
        let cfv_path = a.out.join("cfv.json");
        let text = scene
            .cfv
            .to_string_for(&cfv_path)
            .map_err(|e| CliError::bad_input(e.to_string()))?;
        write(&a.out, "cfv.json", text.as_bytes(), &mut written)?;
    }
    if !scene.cfv.is_empty() {
        write(
            &a.out,
            "cfv.ply",
            rpar_core::cfv::to_ply(&scene.cfv, 1).as_bytes(),
            &mut written,
        )?;
    }
    let found = |name: &str| {
        task_reports
            .iter()
            .find(|r| r["name"] == name)
            .map(|r| r["status"] == "found")
    };
    let number = |name: &str, key: &str| {
        task_reports
            .iter()
            .find(|r| r["name"] == name)
            .and_then(|r| r.pointer(key))
            .and_then(Value::as_f64)
    };
    let mut checks = Vec::new();
    for ex in &scene.file.expect {
        let (ok, got) = match ex {
            Expectation::PathFound(n) => (found(n) == Some(true), json!(found(n))),
            Expectation::NoPath(n) => (found(n) == Some(false), json!(found(n))),
            Expectation::MaxDuration(n, m) => {
                let d = number(n, "/duration_s");
                (d.is_some_and(|d| d <= *m), json!(d))
            }
            Expectation::MaxEffort(n, m) => {
                let d = number(n, "/effort/effort");
                (d.is_some_and(|d| d <= *m), json!(d))
            }
            Expectation::MinSpheres(m) => (scene.cfv.len() >= *m, json!(scene.cfv.len())),
            Expectation::MaxOrthogonalError(n, m) => {
                let rms = curve_reports
                    .iter()
                    .find(|r| r["name"] == n.as_str())
                    .and_then(|r| r.pointer("/orthogonal_error/rms"))
                    .and_then(Value::as_f64);
                (rms.is_some_and(|v| v <= *m), json!(rms))
            }
            Expectation::FollowFound(n) => {
                let f = curve_reports
                    .iter()
                    .find(|r| r["name"] == n.as_str())
                    .is_some_and(|r| r.pointer("/follow/status") == Some(&json!("found")));
                (f, json!(f))
            }
        };
        checks.push(json!({"expect": ex, "ok": ok, "got": got}));
    }
    let all_ok = checks.iter().all(|c| c["ok"] == true);
    let quality = scene.cfv.quality(scene.cfv.default_quality_edge());
    let report = json!({
        "scene": a.scene.display().to_string(),
        "title": scene.file.title,
        "robot": scene.robot.name,
        "cfv": {"spheres": scene.cfv.len(), "quality": quality},
        "tasks": task_reports,
        "curves": curve_reports,
        "expectations": checks,
        "all_expectations_hold": all_ok,
        "files": written,
        "run_s": t0.elapsed().as_secs_f64(),
    });
    write(
        &a.out,
        "report.json",
        serde_json::to_string_pretty(&report)?.as_bytes(),
        &mut Vec::new(),
    )?;
    eprintln!(
        "rpar run: {} task(s), {} curve(s), {} file(s) in {}, expectations {} ({:.1} s)",
        scene.tasks.len(),
        scene.curves.len(),
        written.len() + 1,
        a.out.display(),
        if all_ok { "hold" } else { "FAIL" },
        t0.elapsed().as_secs_f64()
    );
    if all_ok {
        Ok(())
    } else {
        Err(CliError {
            message: format!(
                "expectations failed: {}",
                checks
                    .iter()
                    .filter(|c| c["ok"] != true)
                    .map(|c| format!("{} (got {})", c["expect"], c["got"]))
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
            code: EXIT_NO_SOLUTION,
        })
    }
}
