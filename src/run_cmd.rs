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
use rpar::scene_apply::{curve_requests, plan_requests};
use rpar_core::curve::synth::metrics;
use rpar_core::io::format_csv;
use rpar_curves::{CurveFailed, FollowedPath, LearnedPath};
use rpar_planner::{JobProgress, PlanFailed, PlannedPath};
use rpar_scene::{Expectation, Scene, TaskSpec};
use serde_json::{Value, json};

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

fn write(dir: &Path, name: &str, bytes: &[u8], written: &mut Vec<String>) -> Result<(), CliError> {
    Ok(rpar::export::write(dir, name, bytes, written)?)
}

/// One task's outcome.
enum Outcome {
    Found(Box<PlannedPath>),
    Failed(Box<PlanFailed>),
}

/// The job entities of a run: each task's, and each curve's with whether it follows.
struct RunJobs {
    tasks: Vec<(String, Entity)>,
    curves: Vec<(String, Entity, bool)>,
}

/// The headless app of a scene with its CFV, no camera, and manual time.
fn headless_app(scene: &Scene) -> App {
    let mut app = app::build(scene, Mode::Headless);
    // Scripted runs take their configurations from the scene, not from a camera.
    app.world_mut()
        .remove_resource::<rpar_camera::CameraSource>();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(
        std::time::Duration::from_secs_f64(1.0 / 30.0),
    ));
    // The scene's CFV, first task and curves come in through the session plugin at start-up,
    // as in the window.
    app.finish();
    app.cleanup();
    app.update();
    app
}

/// Spawns every task and curve of the scene as a job request.
fn spawn_jobs(app: &mut App, scene: &Scene) -> RunJobs {
    let world = app.world_mut();
    let tasks = plan_requests(scene)
        .into_iter()
        .map(|r| (r.name.clone(), world.spawn(r).id()))
        .collect();
    let curves = curve_requests(scene)
        .into_iter()
        .map(|(learn, follow)| {
            let name = learn.name.clone();
            let mut ec = world.spawn(learn);
            let follows = follow.is_some();
            if let Some(f) = follow {
                ec.insert(f);
            }
            (name, ec.id(), follows)
        })
        .collect();
    RunJobs { tasks, curves }
}

/// Runs the app until every job has its outcome, with a progress line on a terminal.
fn wait(app: &mut App, jobs: &RunJobs) -> Vec<Outcome> {
    let curve_done = |app: &App| {
        jobs.curves.iter().all(|(_, e, follows)| {
            let w = app.world();
            w.get::<CurveFailed>(*e).is_some()
                || (w.get::<LearnedPath>(*e).is_some()
                    && (!follows || w.get::<FollowedPath>(*e).is_some()))
        })
    };
    let tty = std::io::stderr().is_terminal();
    let mut outcomes: Vec<Option<Outcome>> = jobs.tasks.iter().map(|_| None).collect();
    while outcomes.iter().any(Option::is_none) || !curve_done(app) {
        app.update();
        let world = app.world();
        let mut line = String::new();
        for (name, e, _) in &jobs.curves {
            if let Some(p) = world.get::<JobProgress>(*e)
                && world.get::<CurveFailed>(*e).is_none()
            {
                line += &format!(" {name}: {} {}", p.phase, p.iteration);
            }
        }
        for (i, (name, e)) in jobs.tasks.iter().enumerate() {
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
    outcomes.into_iter().flatten().collect()
}

/// Runs `rpar run`.
pub fn run(a: RunArgs) -> Result<(), CliError> {
    let t0 = Instant::now();
    let scene = Scene::load(&a.scene)?;
    let mut app = headless_app(&scene);
    let jobs = spawn_jobs(&mut app, &scene);
    let outcomes = wait(&mut app, &jobs);
    std::fs::create_dir_all(&a.out).map_err(|e| CliError::write(&a.out, e))?;
    let mut written = Vec::new();
    let source = format!("scene {}", a.scene.display());
    let mut task_reports = Vec::new();
    for ((spec, qs), outcome) in scene.tasks.iter().zip(&outcomes) {
        task_reports.push(task_report(
            &a.out,
            &source,
            &scene.cfv,
            spec,
            qs,
            outcome,
            &mut written,
        )?);
    }
    let mut curve_reports = Vec::new();
    for ((spec, _, truth), (_, e, _)) in scene.curves.iter().zip(&jobs.curves) {
        curve_reports.push(curve_report(
            &a.out,
            &source,
            &scene.cfv,
            app.world(),
            *e,
            &spec.name,
            truth.as_ref(),
            &mut written,
        )?);
    }
    if !scene.cfv.is_empty() {
        let text = scene.cfv.to_string_for(&a.out.join("cfv.json"))?;
        write(&a.out, "cfv.json", text.as_bytes(), &mut written)?;
        write(
            &a.out,
            "cfv.ply",
            rpar_core::cfv::to_ply(&scene.cfv, 1).as_bytes(),
            &mut written,
        )?;
    }
    let checks = expectations(&scene, &task_reports, &curve_reports);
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
    let mut report = report;
    if let Some(reg) = &scene.file.registration {
        // The robot stands where it was registered: every task was solved and planned there.
        report["registration"] = json!({
            "from": reg.from,
            "rms_mm": reg.rms_mm,
            "rms_deg": reg.rms_deg,
            "sigma_mm": reg.sigma_mm,
            "sigma_deg": reg.sigma_deg,
            "mount": scene.file.robot.mount,
            "previous_mount": reg.previous_mount,
            "configurations_moved_rad": scene.registration_moves.iter().map(|(task, moved)| json!({
                "task": task,
                "moved_rad": moved,
            })).collect::<Vec<_>>(),
        });
    }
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
        Err(CliError::no_solution(format!(
            "expectations failed: {}",
            checks
                .iter()
                .filter(|c| c["ok"] != true)
                .map(|c| format!("{} (got {})", c["expect"], c["got"]))
                .collect::<Vec<_>>()
                .join("; ")
        )))
    }
}

/// A task's files and report.
fn task_report(
    out: &Path,
    source: &str,
    cfv: &rpar_core::cfv::Cfv,
    spec: &TaskSpec,
    qs: &[rpar_core::Joints],
    outcome: &Outcome,
    written: &mut Vec<String>,
) -> Result<Value, CliError> {
    Ok(match outcome {
        Outcome::Found(p) => {
            let plan = &p.plan;
            let forced = write_path_files(
                out,
                &PathFiles {
                    name: &spec.name,
                    title: format!("{} — {} ({})", spec.name, p.robot.title, plan.planner),
                    robot: &p.robot,
                    t: &plan.timed.t,
                    q: &plan.timed.q,
                    waypoints: &plan.waypoints,
                    times: &plan.timed.waypoint_times,
                    stops: &plan.stops(),
                    cfv: Some(cfv),
                    source,
                },
                written,
            )?;
            json!({
                "name": spec.name,
                "status": "found",
                "planner": plan.planner,
                "configurations_deg": qs.iter().map(|q| q.iter().map(|v| v.to_degrees()).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "iterations": plan.legs.iter().map(|l| l.stats.iterations).sum::<usize>(),
                "validity_checks": plan.legs.iter().map(|l| l.stats.validity_checks).sum::<u64>(),
                "planning_ms": plan.legs.iter().map(|l| l.stats.planning_ms).sum::<f64>(),
                "refills": plan.legs.iter().map(|l| l.stats.refills).sum::<usize>(),
                // Fine points the CFV forces between the task's stops: corners no blend radius
                // down to 0.5 mm can cut inside it.
                "forced_fine_stops": forced.len(),
                "forced_fine_stops_at": forced.iter().map(|&i| json!({
                    "waypoint": i,
                    "tool_xyz": p.robot.fk(&plan.waypoints[i]).translation.vector.as_slice(),
                })).collect::<Vec<_>>(),
                "legs": plan.legs.iter().zip(&plan.leg_waypoints).map(|(l, post)| json!({
                    "search": l.stats.search,
                    "coarse": l.stats.coarse,
                    "also_tried_coarse": l.stats.also_tried,
                    "planning_ms": l.stats.planning_ms,
                    "iterations": l.stats.iterations,
                    "raw_waypoints": l.waypoints.len(),
                    "waypoints": post.len(),
                })).collect::<Vec<_>>(),
                "waypoints": plan.waypoints.len(),
                "joint_path_length": plan.joint_path_length,
                "duration_s": plan.timed.duration,
                "effort": plan.effort,
                "cost": plan.cost,
            })
        }
        Outcome::Failed(f) => json!({
            "name": spec.name,
            "status": "no_path",
            "failed_leg": f.leg,
            "message": f.error.to_string(),
            "error": serde_json::to_value(&f.error).unwrap_or(Value::Null),
        }),
    })
}

/// A curve's files and report: the learned curve, its error against a known seam, the
/// followed path.
fn curve_report(
    out: &Path,
    source: &str,
    cfv: &rpar_core::cfv::Cfv,
    world: &World,
    e: Entity,
    name: &str,
    truth: Option<&rpar_core::curve::synth::KnownCurve>,
    written: &mut Vec<String>,
) -> Result<Value, CliError> {
    let mut r = json!({"name": name});
    if let Some(f) = world.get::<CurveFailed>(e) {
        r["status"] = json!("failed");
        r["message"] = json!(match f {
            CurveFailed::Learn(x) => format!("learning: {x}"),
            CurveFailed::Follow(x) => format!("following: {x}"),
        });
    }
    if let Some(l) = world.get::<LearnedPath>(e) {
        let samples = l.curve.resample_arc_length(0.002);
        let csv = format_csv(
            &["t", "x", "y", "z", "sx", "sy", "sz"],
            samples
                .iter()
                .map(|s| vec![s.t, s.p.x, s.p.y, s.p.z, s.sd.x, s.sd.y, s.sd.z]),
        );
        write(out, &format!("curve_{name}.csv"), csv.as_bytes(), written)?;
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
    if let Some(fp) = world.get::<FollowedPath>(e) {
        let o = &fp.outcome;
        write_path_files(
            out,
            &PathFiles {
                name,
                title: format!("{name} — following the learned curve ({})", fp.robot.title),
                robot: &fp.robot,
                t: &o.t,
                q: &o.q,
                waypoints: &o.q,
                times: &o.t,
                stops: &[],
                cfv: Some(cfv),
                source,
            },
            written,
        )?;
        r["follow"] = json!({
            "status": "found",
            "samples": o.q.len(),
            "roll_deg": o.roll.to_degrees(),
            "duration_s": o.t.last(),
            "first_failure_at_roll_0": o.attempts.first().and_then(|x| x.failure.clone()),
        });
    }
    Ok(r)
}

/// Each expectation of the scene with its outcome.
fn expectations(scene: &Scene, tasks: &[Value], curves: &[Value]) -> Vec<Value> {
    fn named<'a>(list: &'a [Value], name: &str) -> Option<&'a Value> {
        list.iter().find(|r| r["name"] == name)
    }
    let found = |name: &str| named(tasks, name).map(|r| r["status"] == "found");
    let number = |list: &[Value], name: &str, key: &str| {
        named(list, name)
            .and_then(|r| r.pointer(key))
            .and_then(Value::as_f64)
    };
    scene
        .file
        .expect
        .iter()
        .map(|ex| {
            let (ok, got) = match ex {
                Expectation::PathFound(n) => (found(n) == Some(true), json!(found(n))),
                Expectation::NoPath(n) => (found(n) == Some(false), json!(found(n))),
                Expectation::MaxDuration(n, m) => {
                    let d = number(tasks, n, "/duration_s");
                    (d.is_some_and(|d| d <= *m), json!(d))
                }
                Expectation::MaxEffort(n, m) => {
                    let d = number(tasks, n, "/effort/effort");
                    (d.is_some_and(|d| d <= *m), json!(d))
                }
                Expectation::MinSpheres(m) => (scene.cfv.len() >= *m, json!(scene.cfv.len())),
                Expectation::MaxOrthogonalError(n, m) => {
                    let rms = number(curves, n, "/orthogonal_error/rms");
                    (rms.is_some_and(|v| v <= *m), json!(rms))
                }
                Expectation::FollowFound(n) => {
                    let f = named(curves, n)
                        .is_some_and(|r| r.pointer("/follow/status") == Some(&json!("found")));
                    (f, json!(f))
                }
            };
            json!({"expect": ex, "ok": ok, "got": got})
        })
        .collect()
}
