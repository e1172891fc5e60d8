//! A scene's run, in the process that asks: its Class I tasks planned (`plan_task`, as the
//! window's plan jobs do) and its Class II curves learned (`learn`) and followed (`follow`),
//! the tasks and curves side by side on the work-stealing pool; then, for `rpar run` and each
//! candidate of a comparison, the files and the [`RunReport`]; for a placement's cell, only the
//! [`Measures`].

use std::path::Path;

use nalgebra::Vector3;
use rpar_core::cfv::Cfv;
use rpar_core::curve::synth::{KnownCurve, metrics};
use rpar_core::curve::{CurveError, Demo, LearnReport, LearnedCurve, learn};
use rpar_core::follow::{FollowError, FollowOutcome, FollowSettings, default_curve_t_tool, follow};
use rpar_core::io::format_csv;
use rpar_core::job::JobControl;
use rpar_core::plan::{PlanError, TaskPlan, plan_task};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{Joints, RobotModel};
use rpar_scene::{CurveSpec, Expectation, Scene, TaskSpec};

use crate::RunError;
use crate::export::{PathFiles, write, write_path_files};
use crate::report::{
    CfvReport, CurveReport, CurveStatus, ExpectationOutcome, FollowReport, FollowStatus,
    ForcedStop, FoundTask, Got, LegReport, Measures, MovedTask, NoPathTask, OrthogonalError,
    RegistrationReport, RunReport, TaskReport,
};

/// A curve learned from its demonstrations (its robot does not matter).
pub type Learning = Result<(LearnedCurve, LearnReport), CurveError>;

/// A task planned: every leg, or the leg that failed and why.
pub type Planning = Result<TaskPlan, (usize, Box<PlanError>)>;

/// A curve's outcome.
#[derive(Debug, Clone)]
pub struct CurveRun {
    /// The curve's name.
    pub name: String,
    /// Learned, or why not.
    pub learned: Learning,
    /// Followed (when the scene follows it and it was learned), or why not.
    pub follow: Option<Result<FollowOutcome, FollowError>>,
}

/// What a run computed, before anything is written.
#[derive(Debug, Clone)]
pub struct Runs {
    /// The robot, on its mount.
    pub robot: RobotModel,
    /// Each task with its configurations and outcome.
    pub tasks: Vec<(TaskSpec, Vec<Joints>, Planning)>,
    /// Each curve's outcome.
    pub curves: Vec<CurveRun>,
}

/// Learns each curve of `scene` (side by side).
pub fn learn_curves(
    curves: &[(CurveSpec, Vec<Demo>, Option<KnownCurve>)],
    control: &JobControl,
) -> Vec<Learning> {
    use rayon::prelude::*;
    curves
        .par_iter()
        .map(|(spec, demos, _)| {
            let polyline: Option<Vec<Vector3<f64>>> = (spec.polyline.len() >= 2)
                .then(|| spec.polyline.iter().map(|p| Vector3::from(*p)).collect());
            let settings = spec.learner.clone().unwrap_or_default();
            learn(demos, polyline.as_deref(), &settings, control)
        })
        .collect()
}

/// The follower's settings and tool frame for a curve, as the window's curve panel sets them
/// from a scene: its spacing (default 5 mm), speed and `curve_T_tool` (default the robot's).
fn follow_settings(
    spec: &CurveSpec,
    robot: &RobotModel,
) -> Option<(f64, FollowSettings, rpar_core::Pose, Vector3<f64>)> {
    let f = spec.follow.as_ref()?;
    let settings = FollowSettings {
        speed: f.speed,
        ..FollowSettings::default()
    };
    let tool = f
        .tool
        .map_or_else(|| default_curve_t_tool(robot), |t| t.pose());
    Some((f.spacing, settings, tool, Vector3::from(f.start_tip)))
}

/// Follows one learned curve with `robot` inside `cfv`.
fn follow_curve(
    robot: &RobotModel,
    cfv: &Cfv,
    spec: &CurveSpec,
    learned: &Learning,
    control: &JobControl,
) -> Option<Result<FollowOutcome, FollowError>> {
    let (spacing, settings, tool, tip) = follow_settings(spec, robot)?;
    let (curve, _) = learned.as_ref().ok()?;
    let points: Vec<Vector3<f64>> = curve
        .resample_arc_length(spacing)
        .iter()
        .map(|s| s.p)
        .collect();
    let v = Validator::new(robot, cfv, &[], CheckSettings::default());
    Some(follow(&v, &points, &tip, &tool, &settings, control))
}

/// Plans each task with `robot` inside `cfv`, side by side.
pub fn plan_tasks(
    robot: &RobotModel,
    cfv: &Cfv,
    tasks: &[(TaskSpec, Vec<Joints>)],
    control: &JobControl,
) -> Vec<Planning> {
    use rayon::prelude::*;
    tasks
        .par_iter()
        .map(|(spec, qs)| {
            let v = Validator::new(robot, cfv, &[], CheckSettings::default());
            plan_task(robot, &v, qs, &spec.settings, control)
        })
        .collect()
}

/// Each curve followed by `robot` inside `cfv` with its learning (side by side).
fn curve_runs(
    robot: &RobotModel,
    cfv: &Cfv,
    curves: &[(CurveSpec, Vec<Demo>, Option<KnownCurve>)],
    learned: &[Learning],
    control: &JobControl,
) -> Vec<CurveRun> {
    use rayon::prelude::*;
    curves
        .par_iter()
        .zip(learned)
        .map(|((spec, _, _), l)| CurveRun {
            name: spec.name.clone(),
            follow: follow_curve(robot, cfv, spec, l, control),
            learned: l.clone(),
        })
        .collect()
}

/// The tasks with their outcomes, in order.
fn with_plans(
    tasks: &[(TaskSpec, Vec<Joints>)],
    plans: Vec<Planning>,
) -> Vec<(TaskSpec, Vec<Joints>, Planning)> {
    tasks
        .iter()
        .zip(plans)
        .map(|((spec, qs), p)| (spec.clone(), qs.clone(), p))
        .collect()
}

/// Runs `robot` through `tasks` and the curves (learned already: a curve's learning does not
/// depend on the robot) inside `cfv`: the tasks planned and the curves followed side by side.
pub fn run_with(
    robot: &RobotModel,
    cfv: &Cfv,
    tasks: &[(TaskSpec, Vec<Joints>)],
    curves: &[(CurveSpec, Vec<Demo>, Option<KnownCurve>)],
    learned: &[Learning],
    control: &JobControl,
) -> Runs {
    let (plans, curves) = rayon::join(
        || plan_tasks(robot, cfv, tasks, control),
        || curve_runs(robot, cfv, curves, learned, control),
    );
    Runs {
        robot: robot.clone(),
        tasks: with_plans(tasks, plans),
        curves,
    }
}

/// Runs a scene: its tasks planned while its curves are learned and then followed.
pub fn run_scene(scene: &Scene, control: &JobControl) -> Runs {
    let (robot, cfv) = (&scene.robot, &scene.cfv);
    let (plans, curves) = rayon::join(
        || plan_tasks(robot, cfv, &scene.tasks, control),
        || {
            let learned = learn_curves(&scene.curves, control);
            curve_runs(robot, cfv, &scene.curves, &learned, control)
        },
    );
    Runs {
        robot: robot.clone(),
        tasks: with_plans(&scene.tasks, plans),
        curves,
    }
}

/// Whether any outcome of the run says it was cancelled.
pub fn cancelled(runs: &Runs) -> bool {
    runs.tasks
        .iter()
        .any(|(_, _, p)| matches!(p, Err((_, e)) if matches!(**e, PlanError::Cancelled { .. })))
        || runs.curves.iter().any(|c| {
            matches!(c.learned, Err(CurveError::Cancelled))
                || matches!(c.follow, Some(Err(FollowError::Cancelled)))
        })
}

/// The smallest manipulability ([`RobotModel::manipulability`]) and CFV clearance of the end
/// effector over a path.
fn path_margins(robot: &RobotModel, cfv: &Cfv, q: &[Joints]) -> (f64, Option<f64>) {
    let settings = rpar_core::cfv::ContainSettings::default();
    let mut manip = f64::INFINITY;
    let mut clearance: Option<f64> = None;
    for qi in q {
        manip = manip.min(robot.manipulability(qi));
        if !cfv.is_empty() {
            let ee = &robot.end_effector;
            let c = cfv.contains_cylinder(
                &robot.end_effector_pose(qi),
                ee.radius,
                ee.length,
                &settings,
            );
            clearance = Some(clearance.map_or(c.clearance, |m: f64| m.min(c.clearance)));
        }
    }
    (manip, clearance)
}

impl Measures {
    /// The measures of a run inside `cfv`: legs, cycle (tasks and followed curves), effort,
    /// peak torque against the limits, and the found paths' margins.
    pub fn of(runs: &Runs, cfv: &Cfv) -> Self {
        let robot = &runs.robot;
        let (mut legs, mut found, mut ms, mut cycle, mut length, mut effort) =
            (0usize, 0usize, 0.0, 0.0, 0.0, 0.0);
        let mut peak = vec![0.0f64; robot.dof()];
        let (mut manip, mut clearance) = (f64::INFINITY, None::<f64>);
        for (_, qs, outcome) in &runs.tasks {
            let n = qs.len().saturating_sub(1);
            legs += n;
            let Ok(plan) = outcome else { continue };
            found += n;
            ms += plan.legs.iter().map(|l| l.stats.planning_ms).sum::<f64>();
            cycle += plan.timed.duration;
            length += plan.joint_path_length;
            effort += plan.effort.effort;
            for (p, v) in peak.iter_mut().zip(&plan.effort.peak_torque) {
                *p = p.max(v.abs());
            }
            let (m, c) = path_margins(robot, cfv, &plan.timed.q);
            manip = manip.min(m);
            clearance = match (clearance, c) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
        }
        let followed: Vec<&FollowOutcome> = runs
            .curves
            .iter()
            .filter_map(|c| c.follow.as_ref().and_then(|f| f.as_ref().ok()))
            .collect();
        for f in &followed {
            cycle += f.t.last().copied().unwrap_or(0.0);
        }
        let ratio = robot.torque_ratio(&peak);
        Self {
            legs_found: found,
            legs,
            planning_ms: ms,
            cycle_s: cycle,
            joint_path_rad: length,
            effort,
            torque_limits_nm: robot.effort_limits(),
            peak_torque_ratio: ratio.map(|(r, _)| r),
            peak_torque_joint: ratio.map(|(_, j)| j + 1),
            peak_torque_nm: peak,
            min_manipulability: manip.is_finite().then_some(manip),
            min_clearance_m: clearance,
            curves_followed: followed.len(),
            // A curve the scene only learns is not the robot's to follow.
            curves: runs
                .curves
                .iter()
                .filter(|c| c.follow.is_some() || c.learned.is_err())
                .count(),
        }
    }
}

/// A found task's report; `forced` are the fine points its programs were given.
fn found_task(
    robot: &RobotModel,
    spec: &TaskSpec,
    qs: &[Joints],
    plan: &TaskPlan,
    forced: &[usize],
) -> FoundTask {
    FoundTask {
        name: spec.name.clone(),
        planner: plan.planner.clone(),
        configurations_deg: qs
            .iter()
            .map(|q| q.iter().map(|v| v.to_degrees()).collect())
            .collect(),
        iterations: plan.legs.iter().map(|l| l.stats.iterations).sum(),
        validity_checks: plan.legs.iter().map(|l| l.stats.validity_checks).sum(),
        planning_ms: plan.legs.iter().map(|l| l.stats.planning_ms).sum(),
        refills: plan.legs.iter().map(|l| l.stats.refills).sum(),
        forced_fine_stops: forced.len(),
        forced_fine_stops_at: forced
            .iter()
            .map(|&i| {
                let p = robot.fk(&plan.waypoints[i]).translation.vector;
                ForcedStop {
                    waypoint: i,
                    tool_xyz: [p.x, p.y, p.z],
                }
            })
            .collect(),
        legs: plan
            .legs
            .iter()
            .zip(&plan.leg_waypoints)
            .map(|(l, post)| LegReport {
                search: l.stats.search.to_string(),
                coarse: l.stats.coarse,
                tried: l.stats.tried.clone(),
                guided: l.stats.guided,
                planning_ms: l.stats.planning_ms,
                iterations: l.stats.iterations,
                raw_waypoints: l.waypoints.len(),
                waypoints: post.len(),
                from_goal: l.stats.from_goal,
            })
            .collect(),
        waypoints: plan.waypoints.len(),
        joint_path_length: plan.joint_path_length,
        duration_s: plan.timed.duration,
        effort: plan.effort.clone(),
        cost: plan.cost,
    }
}

/// Writes a task's files (the timed path, programs, plot); its report.
fn write_task(
    out: &Path,
    source: &str,
    robot: &RobotModel,
    cfv: &Cfv,
    (spec, qs, outcome): &(TaskSpec, Vec<Joints>, Planning),
    written: &mut Vec<String>,
) -> Result<TaskReport, RunError> {
    Ok(match outcome {
        Ok(plan) => {
            let forced = write_path_files(
                out,
                &PathFiles {
                    name: &spec.name,
                    title: format!("{} — {} ({})", spec.name, robot.title, plan.planner),
                    robot,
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
            TaskReport::Found(Box::new(found_task(robot, spec, qs, plan, &forced)))
        }
        Err((leg, error)) => TaskReport::NoPath(NoPathTask {
            name: spec.name.clone(),
            failed_leg: *leg,
            message: error.to_string(),
            error: (**error).clone(),
        }),
    })
}

/// Writes a curve's files (the learned curve's samples, the followed path); its report.
fn write_curve(
    out: &Path,
    source: &str,
    robot: &RobotModel,
    cfv: &Cfv,
    run: &CurveRun,
    truth: Option<&KnownCurve>,
    written: &mut Vec<String>,
) -> Result<CurveReport, RunError> {
    let name = &run.name;
    let mut r = CurveReport {
        name: name.clone(),
        status: CurveStatus::Learned,
        message: None,
        learned: None,
        length: None,
        orthogonal_error: None,
        follow: None,
    };
    let failure = match (&run.learned, &run.follow) {
        (Err(e), _) => Some(format!("learning: {e}")),
        (Ok(_), Some(Err(e))) => Some(format!("following: {e}")),
        _ => None,
    };
    if let Some(m) = failure {
        r.status = CurveStatus::Failed;
        r.message = Some(m);
    }
    if let Ok((curve, report)) = &run.learned {
        let samples = curve.resample_arc_length(0.002);
        let csv = format_csv(
            &["t", "x", "y", "z", "sx", "sy", "sz"],
            samples
                .iter()
                .map(|s| vec![s.t, s.p.x, s.p.y, s.p.z, s.sd.x, s.sd.y, s.sd.z]),
        );
        write(out, &format!("curve_{name}.csv"), csv.as_bytes(), written)?;
        r.learned = Some(report.clone());
        r.length = Some(curve.length());
        if let Some(t) = truth {
            let pts: Vec<Vector3<f64>> = samples.iter().map(|s| s.p).collect();
            let m = metrics(&pts, t);
            r.orthogonal_error = Some(OrthogonalError {
                rms: m.rms,
                max: m.max,
                end_gaps: [m.end_gaps.0, m.end_gaps.1],
            });
        }
    }
    if let Some(Ok(o)) = &run.follow {
        write_path_files(
            out,
            &PathFiles {
                name,
                title: format!("{name} — following the learned curve ({})", robot.title),
                robot,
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
        r.follow = Some(FollowReport {
            status: FollowStatus::Found,
            samples: o.q.len(),
            roll_deg: o.roll.to_degrees(),
            duration_s: o.t.last().copied(),
            first_failure_at_roll_0: o.attempts.first().and_then(|x| x.failure.clone()),
        });
    }
    Ok(r)
}

/// Each expectation of the scene with its outcome.
fn expectations(
    expect: &[Expectation],
    spheres: usize,
    tasks: &[TaskReport],
    curves: &[CurveReport],
) -> Vec<ExpectationOutcome> {
    let task = |n: &str| tasks.iter().find(|t| t.name() == n);
    let curve = |n: &str| curves.iter().find(|c| c.name == n);
    let found = |n: &str| task(n).map(|t| t.found().is_some());
    expect
        .iter()
        .map(|ex| {
            let (ok, got) = match ex {
                Expectation::PathFound(n) => (found(n) == Some(true), Got::Flag(found(n))),
                Expectation::NoPath(n) => (found(n) == Some(false), Got::Flag(found(n))),
                Expectation::MaxDuration(n, m) => {
                    let d = task(n).and_then(TaskReport::found).map(|f| f.duration_s);
                    (d.is_some_and(|d| d <= *m), Got::Number(d))
                }
                Expectation::MaxEffort(n, m) => {
                    let d = task(n).and_then(TaskReport::found).map(|f| f.effort.effort);
                    (d.is_some_and(|d| d <= *m), Got::Number(d))
                }
                Expectation::MinSpheres(m) => (spheres >= *m, Got::Count(spheres)),
                Expectation::MaxOrthogonalError(n, m) => {
                    let rms = curve(n)
                        .and_then(|c| c.orthogonal_error.as_ref())
                        .map(|e| e.rms);
                    (rms.is_some_and(|v| v <= *m), Got::Number(rms))
                }
                Expectation::FollowFound(n) => {
                    let f = curve(n).is_some_and(|c| c.follow.is_some());
                    (f, Got::Flag(Some(f)))
                }
            };
            ExpectationOutcome {
                expect: ex.clone(),
                ok,
                got,
            }
        })
        .collect()
}

/// The run's files in order (each task's, each curve's, the CFV's), with the tasks' and curves'
/// reports and the names written.
fn write_files(
    out: &Path,
    scene_name: &str,
    scene: &Scene,
    runs: &Runs,
) -> Result<(Vec<TaskReport>, Vec<CurveReport>, Vec<String>), RunError> {
    let mut written = Vec::new();
    let source = format!("scene {scene_name}");
    let robot = &runs.robot;
    let tasks = runs
        .tasks
        .iter()
        .map(|t| write_task(out, &source, robot, &scene.cfv, t, &mut written))
        .collect::<Result<Vec<_>, _>>()?;
    let curves = runs
        .curves
        .iter()
        .zip(&scene.curves)
        .map(|(c, (_, _, truth))| {
            write_curve(
                out,
                &source,
                robot,
                &scene.cfv,
                c,
                truth.as_ref(),
                &mut written,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    if !scene.cfv.is_empty() {
        let text = scene.cfv.to_string_for(&out.join("cfv.json"))?;
        write(out, "cfv.json", text.as_bytes(), &mut written)?;
        write(
            out,
            "cfv.ply",
            rpar_core::cfv::to_ply(&scene.cfv, 1).as_bytes(),
            &mut written,
        )?;
    }
    Ok((tasks, curves, written))
}

/// Writes a run's files into `out` (each task's path, programs and plot; each curve's samples
/// and path; the CFV as JSON and PLY; `report.json`, last) and returns its report. `scene_name`
/// is the scene file as the user gave it; `started` when the run began.
pub fn write_run(
    out: &Path,
    scene_name: &str,
    scene: &Scene,
    runs: &Runs,
    started: std::time::Instant,
) -> Result<RunReport, RunError> {
    std::fs::create_dir_all(out).map_err(|source| RunError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    // The CFV's quality (a dense estimate of the union's volume, a fifth of a case study's run)
    // is worked out beside the files, which are written one after another.
    let (quality, files) = rayon::join(
        || scene.cfv.quality(scene.cfv.default_quality_edge()),
        || write_files(out, scene_name, scene, runs),
    );
    let (tasks, curves, written) = files?;
    let checks = expectations(&scene.file.expect, scene.cfv.len(), &tasks, &curves);
    let report = RunReport {
        scene: scene_name.to_string(),
        title: scene.file.title.clone(),
        robot: scene.robot.name.clone(),
        cfv: CfvReport {
            spheres: scene.cfv.len(),
            quality,
        },
        all_expectations_hold: checks.iter().all(|c| c.ok),
        expectations: checks,
        tasks,
        curves,
        files: written,
        run_s: started.elapsed().as_secs_f64(),
        // The robot stands where it was registered: every task was solved and planned there.
        registration: scene
            .file
            .registration
            .as_ref()
            .map(|reg| RegistrationReport {
                from: reg.from.clone(),
                rms_mm: reg.rms_mm,
                rms_deg: reg.rms_deg,
                sigma_mm: reg.sigma_mm,
                sigma_deg: reg.sigma_deg,
                mount: scene.file.robot.mount,
                previous_mount: reg.previous_mount,
                configurations_moved_rad: scene
                    .registration_moves
                    .iter()
                    .map(|(task, moved)| MovedTask {
                        task: task.clone(),
                        moved_rad: moved.clone(),
                    })
                    .collect(),
            }),
    };
    let text = serde_json::to_string_pretty(&report)?;
    write(out, "report.json", text.as_bytes(), &mut Vec::new())?;
    Ok(report)
}
