//! The window's workflow under headless schedules (`MinimalPlugins` plus the plugins under
//! test, manual time, the fake camera): painting the CFV from the probe and undoing it,
//! selecting configurations (refused outside the CFV), planning through the task pool with
//! cancel, playback, Cartesian jogging, recording and learning a curve, the workflow states,
//! and saving and loading the session.

use crate::harness;

use bevy::prelude::*;
use harness::{FakeCamera, at};
use nalgebra::Vector3;
use rpar_cfv::{CfvCommand, CfvSphere, CfvVolume};
use rpar_core::pose::Pose;
use rpar_markers::{Erase, LatchProbeAction, Paint, ProbeAction, Record};
use rpar_planner::{
    CurrentPlan, PlanCommand, PlanFailed, PlanJob, PlannedPath, Role, SelectCommand, Selection,
};
use rpar_robot::{
    Jog, JogFrame, JointState, Playback, PlaybackCommand, Robot, SetJoints, Trajectory, VolumeCheck,
};
use rpar_schedule::{Methodology, Navigate, Notice, Step, Workflow, WorkflowFacts};

const BASE: u32 = 0;
const PROBE: u32 = 1;
/// The probe's tip offset in its marker frame (assets/markers/bench.ron).
const TIP: [f64; 3] = [0.0, 0.0, -0.10];

/// The probe marker pose that puts its tip at `tip` (marker face up, tip below it).
fn probe_for_tip(tip: [f64; 3]) -> Pose {
    // Face up means the marker's z is the base z, so the tip is 10 cm below the marker.
    at(
        [tip[0] - TIP[0], tip[1] - TIP[1], tip[2] - TIP[2]],
        [0.0, 0.0, 0.0],
    )
}

fn sees(tip: [f64; 3]) -> [(u32, Pose); 2] {
    [(BASE, Pose::identity()), (PROBE, probe_for_tip(tip))]
}

fn sphere_entities(app: &mut App) -> usize {
    let w = app.world_mut();
    w.query::<&CfvSphere>().iter(w).count()
}

fn full_app(robot: &str) -> App {
    let mut app = harness::unstarted(robot);
    app.add_plugins((
        rpar_schedule::WorkflowPlugin,
        rpar_cfv::CfvPlugin,
        rpar_planner::PlannerPlugin,
        rpar_curves::CurvesPlugin,
    ));
    harness::start(&mut app);
    app
}

#[test]
fn painting_from_the_probe_makes_sphere_entities_and_undo_removes_them() {
    let mut app = full_app("irb120");
    let mut cam = FakeCamera::default();
    cam.frames(&mut app, 3, &sees([0.3, 0.0, 0.3]));
    let r0 = {
        let b = app.world().resource::<rpar_cfv::Brush>();
        b.virtual_radius().expect("r0")
    };
    // A 30 cm stroke along x, one sample per frame, every 5 mm.
    app.world_mut()
        .write_message(LatchProbeAction::<Paint>::new(true));
    let moves: Vec<[f64; 3]> = (0..=60)
        .map(|i| [0.3 + 0.005 * i as f64, 0.0, 0.3])
        .collect();
    // The tips the painter saw (tracked and smoothed), one per frame.
    let mut samples = Vec::new();
    for s in &moves {
        cam.frame(&mut app, &sees(*s));
        let tip = app
            .world()
            .resource::<rpar_markers::ProbeState>()
            .tip
            .expect("tip");
        samples.push([tip.x, tip.y, tip.z]);
    }
    app.world_mut()
        .write_message(LatchProbeAction::<Paint>::new(false));
    cam.frames(&mut app, 2, &sees([0.6, 0.0, 0.3]));
    let volume = app.world().resource::<CfvVolume>().0.clone();
    assert!(volume.len() >= 2, "a stroke adds spheres: {}", volume.len());
    assert_eq!(
        sphere_entities(&mut app),
        volume.len(),
        "one entity per sphere"
    );
    // Oracle: every sample point is covered by the union; spheres are r0 and centred on samples.
    for s in &samples {
        assert!(volume.contains_point(&nalgebra::Point3::new(s[0], s[1], s[2])));
    }
    for sp in volume.spheres() {
        assert!((sp.radius - r0).abs() < 1e-12);
        let on_a_sample = samples
            .iter()
            .any(|s| (Vector3::from(*s) - sp.center).norm() < 1e-6);
        assert!(
            on_a_sample,
            "no interpolation: every sphere sits on a probe sample"
        );
    }
    let status = app.world().resource::<rpar_cfv::CfvStatus>().clone();
    let last = status.last_stroke.expect("the stroke closed");
    assert_eq!(last.samples, samples.len());
    assert!(last.skipped > 0, "samples already covered add nothing");
    assert_eq!(last.added, volume.len());
    // A second stroke elsewhere, then undo removes only it.
    app.world_mut()
        .write_message(LatchProbeAction::<Paint>::new(true));
    for i in 0..10 {
        cam.frame(&mut app, &sees([0.3, 0.2 + 0.01 * i as f64, 0.3]));
    }
    app.world_mut()
        .write_message(LatchProbeAction::<Paint>::new(false));
    cam.frames(&mut app, 2, &sees([0.3, 0.3, 0.3]));
    let two = app.world().resource::<CfvVolume>().0.len();
    assert!(two > volume.len());
    assert_eq!(sphere_entities(&mut app), two);
    app.world_mut().write_message(CfvCommand::Undo);
    cam.frames(&mut app, 2, &sees([0.3, 0.3, 0.3]));
    assert_eq!(app.world().resource::<CfvVolume>().0.len(), volume.len());
    assert_eq!(sphere_entities(&mut app), volume.len());
    app.world_mut().write_message(CfvCommand::Undo);
    cam.frames(&mut app, 2, &sees([0.3, 0.3, 0.3]));
    assert_eq!(
        sphere_entities(&mut app),
        0,
        "undo of the first stroke empties it"
    );
    // Erasing removes exactly the spheres the eraser ball meets.
    app.world_mut().write_message(CfvCommand::Undo);
    cam.frames(&mut app, 2, &sees([0.3, 0.3, 0.3]));
    assert_eq!(sphere_entities(&mut app), 0, "nothing left to undo");
    let mut cfv = rpar_core::cfv::Cfv::new();
    cfv.paint_stroke(
        &moves.iter().map(|s| Vector3::from(*s)).collect::<Vec<_>>(),
        0.06,
        &rpar_core::cfv::Margins::default(),
    );
    app.world_mut().resource_mut::<CfvVolume>().0 = cfv.clone();
    cam.frames(&mut app, 30, &sees([0.45, 0.0, 0.3]));
    assert_eq!(sphere_entities(&mut app), cfv.len());
    let eraser = app.world().resource::<rpar_cfv::Brush>().erase_radius;
    let tip = app
        .world()
        .resource::<rpar_markers::ProbeState>()
        .tip
        .expect("tip");
    let hit = cfv
        .spheres()
        .iter()
        .filter(|s| (s.center - tip).norm() < s.radius + eraser)
        .count();
    assert!(hit > 0);
    app.world_mut()
        .write_message(LatchProbeAction::<Erase>::new(true));
    cam.frame(&mut app, &sees([0.45, 0.0, 0.3]));
    let tip2 = app
        .world()
        .resource::<rpar_markers::ProbeState>()
        .tip
        .expect("tip");
    assert!((tip2 - tip).norm() < 1e-9, "the probe held still");
    app.world_mut()
        .write_message(LatchProbeAction::<Erase>::new(false));
    cam.frames(&mut app, 1, &sees([0.45, 0.0, 0.3]));
    assert_eq!(app.world().resource::<CfvVolume>().0.len(), cfv.len() - hit);
    assert_eq!(sphere_entities(&mut app), cfv.len() - hit);
}

/// An app on the reference task (PUMA 560 in a 40-sphere tube), the robot at `q`.
fn reference_app() -> (App, rpar_core::Joints, rpar_core::Joints) {
    let (_, a, b, cfv) = rpar_core::scenario::reference_task().expect("task");
    let mut app = full_app("puma560");
    app.insert_resource(CfvVolume(cfv));
    app.update();
    (app, a, b)
}

fn put_robot(app: &mut App, q: rpar_core::Joints) {
    app.world_mut().write_message(SetJoints(q));
    app.update();
    app.update();
}

#[test]
fn selections_outside_the_cfv_are_refused_and_inside_accepted() {
    let (mut app, a, b) = reference_app();
    // Far outside the tube: refused, with the reason.
    let outside = rpar_core::Joints::from([2.5, 0.0, -1.0, 0.0, 0.5, 0.0]);
    put_robot(&mut app, outside);
    let check = harness::single::<VolumeCheck, Robot>(&mut app);
    assert!(check.outside(), "the robot is shown outside the CFV");
    app.world_mut()
        .write_message(SelectCommand::TakeCurrent(Role::Start));
    app.update();
    let s = app.world().resource::<Selection>().clone();
    assert!(s.start.is_none());
    let Some(Notice::Failed(msg)) = s.message else {
        panic!("refused: {:?}", s.message);
    };
    assert!(
        msg.contains("start refused") && msg.contains("CFV"),
        "{msg}"
    );
    // Inside: accepted.
    put_robot(&mut app, a);
    assert_eq!(
        harness::single::<VolumeCheck, Robot>(&mut app).0,
        Some(Ok(()))
    );
    app.world_mut()
        .write_message(SelectCommand::TakeCurrent(Role::Start));
    app.update();
    put_robot(&mut app, b);
    app.world_mut()
        .write_message(SelectCommand::TakeCurrent(Role::Goal));
    app.update();
    let s = app.world().resource::<Selection>().clone();
    assert!((s.start.expect("start") - a).norm() < 1e-12);
    assert!((s.goal.expect("goal") - b).norm() < 1e-12);
    // Past a joint limit: refused (the robot's own limits, not only the CFV).
    let robot = harness::single::<Robot, Robot>(&mut app).model;
    let mut past = a;
    past[0] = robot.links[0].limits.1 + 0.2;
    app.world_mut()
        .write_message(SelectCommand::Take(Role::Intermediate, past));
    app.update();
    let s = app.world().resource::<Selection>().clone();
    assert!(s.intermediates.is_empty());
    assert!(
        matches!(&s.message, Some(Notice::Failed(m)) if m.contains("limit")),
        "{:?}",
        s.message
    );
    let facts = app.world().resource::<WorkflowFacts>().clone();
    assert_eq!(facts.configurations, 2);
    assert!(facts.has_goal);
}

#[test]
fn planning_the_selection_runs_to_a_playable_path_and_cancel_leaves_no_job() {
    let (mut app, a, b) = reference_app();
    app.world_mut()
        .write_message(SelectCommand::Take(Role::Start, a));
    app.world_mut()
        .write_message(SelectCommand::Take(Role::Goal, b));
    app.update();
    // Cancel first: the job stops and leaves a failure, no job.
    app.world_mut().write_message(PlanCommand::Start);
    app.update();
    let e = app
        .world()
        .resource::<CurrentPlan>()
        .0
        .expect("plan entity");
    assert!(app.world().get::<PlanJob>(e).is_some());
    assert!(app.world().resource::<WorkflowFacts>().planning);
    app.world_mut().write_message(PlanCommand::Cancel);
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<PlanJob>(e)
        .is_none()));
    let failed = app.world().get::<PlanFailed>(e).expect("cancelled").clone();
    assert!(
        matches!(failed.error, rpar_core::plan::PlanError::Cancelled { .. }),
        "{:?}",
        failed.error
    );
    {
        let w = app.world_mut();
        assert_eq!(w.query::<&PlanJob>().iter(w).count(), 0, "no job left");
    }
    // Then a full plan: a PlannedPath with a Trajectory that plays back.
    app.world_mut().write_message(PlanCommand::Start);
    app.update();
    let e2 = app
        .world()
        .resource::<CurrentPlan>()
        .0
        .expect("plan entity");
    assert_ne!(e, e2);
    assert!(app.world().get_entity(e).is_err(), "the old plan is gone");
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<PlannedPath>(e2)
        .is_some()));
    let tr = app
        .world()
        .get::<Trajectory>(e2)
        .expect("trajectory")
        .clone();
    let plan = app
        .world()
        .get::<PlannedPath>(e2)
        .expect("plan")
        .plan
        .clone();
    assert_eq!(tr.t, plan.timed.t);
    assert!(app.world().resource::<WorkflowFacts>().planned);
    // Playback poses the robot at the interpolated joints; seek and step work.
    let robot = harness::single::<Robot, Robot>(&mut app).model;
    app.world_mut().write_message(PlaybackCommand::Play(e2));
    app.update();
    let half = tr.duration() / 2.0;
    app.world_mut().write_message(PlaybackCommand::Seek(half));
    app.update();
    let q = harness::single::<JointState, Robot>(&mut app).q;
    assert!((q - tr.at(half)).norm() < 1e-12);
    let i = tr.index_at(half);
    app.world_mut().write_message(PlaybackCommand::Step(1));
    app.update();
    let pb = app.world().resource::<Playback>().clone();
    assert!(!pb.playing);
    assert_eq!(pb.time, tr.t[i + 1]);
    assert!((harness::single::<JointState, Robot>(&mut app).q - tr.q[i + 1]).norm() < 1e-12);
    // Playing advances by the frame time times the speed.
    app.world_mut().write_message(PlaybackCommand::Speed(2.0));
    app.world_mut().write_message(PlaybackCommand::Resume);
    app.update();
    let pb2 = app.world().resource::<Playback>().clone();
    assert!((pb2.time - (tr.t[i + 1] + 2.0 * harness::DT)).abs() < 1e-9);
    // Trajectory oracle: the torque is the robot's gravity torque, and the effort sums the
    // segment efforts.
    let k = tr.t.len() / 3;
    assert!((tr.torque[k] - robot.gravity_torque(&tr.q[k])).norm() < 1e-9);
    let effort: f64 =
        tr.q.windows(2)
            .map(|w| rpar_core::dynamics::segment_effort(&robot, &w[0], &w[1]))
            .sum();
    assert!((tr.effort[tr.effort.len() - 1] - effort).abs() < 1e-9);
    // The window's Export writes every program the robot gets, over the plan's waypoints.
    let dir = std::env::temp_dir().join(format!("rpar-workflow-export-{}", std::process::id()));
    let said = rpar::session::export(app.world_mut(), &dir).expect("export");
    for format in rpar_core::program::Format::for_robot(&robot) {
        if format == rpar_core::program::Format::Csv {
            continue;
        }
        for suffix in format.suffixes() {
            let file = dir.join(format!("{}{suffix}", tr.name));
            assert!(file.is_file(), "{} missing ({said})", file.display());
        }
    }
    let script =
        std::fs::read_to_string(dir.join(format!("{}.script", tr.name))).expect("urscript");
    assert_eq!(
        script
            .lines()
            .filter(|l| l.trim_start().starts_with("movej("))
            .count(),
        plan.waypoints.len()
    );
}

#[test]
fn jogging_moves_the_tool_by_the_step_in_the_base_and_tool_frames() {
    let mut app = full_app("irb120");
    let robot = harness::single::<Robot, Robot>(&mut app).model;
    let q0 = rpar_core::Joints::from([0.1, 0.2, 0.1, 0.3, 0.6, -0.2]);
    put_robot(&mut app, q0);
    let before = robot.fk(&q0);
    app.world_mut().write_message(Jog {
        frame: JogFrame::Base,
        axis: 0,
        amount: 0.01,
    });
    for _ in 0..60 {
        app.update();
    }
    let q = harness::single::<JointState, Robot>(&mut app).q;
    let after = robot.fk(&q);
    let d = after.translation.vector - before.translation.vector;
    assert!(
        (d - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-6,
        "moved {d:?}"
    );
    assert!(after.rotation.angle_to(&before.rotation) < 1e-6);
    assert!(
        !app.world().resource::<rpar_robot::ProbeTool>().drive,
        "jogging takes the robot off the probe"
    );
    // Tool frame: 5° about the tool's own z keeps the tool point and turns about its axis.
    app.world_mut().write_message(Jog {
        frame: JogFrame::Tool,
        axis: 5,
        amount: 5f64.to_radians(),
    });
    for _ in 0..60 {
        app.update();
    }
    let q2 = harness::single::<JointState, Robot>(&mut app).q;
    let turned = robot.fk(&q2);
    assert!((turned.translation.vector - after.translation.vector).norm() < 1e-6);
    let rel = after.rotation.inverse() * turned.rotation;
    let axis = rel.axis().expect("turned").into_inner();
    assert!((rel.angle() - 5f64.to_radians()).abs() < 1e-6);
    assert!(
        (axis - Vector3::z()).norm() < 1e-6,
        "about the tool z: {axis:?}"
    );
}

#[test]
fn the_workflow_advances_only_when_a_step_is_ready_and_always_goes_back() {
    let (mut app, a, b) = reference_app();
    let step = |app: &App| *app.world().resource::<State<Step>>().get();
    app.world_mut().insert_resource(CfvVolume::default());
    app.update();
    assert_eq!(step(&app), Step::Familiarise);
    assert_eq!(go(&mut app, Navigate::Next), Step::PaintCfv);
    // No CFV yet: selecting is refused, with the reason.
    assert_eq!(go(&mut app, Navigate::Next), Step::PaintCfv);
    let why = app
        .world()
        .resource::<Workflow>()
        .message
        .clone()
        .expect("why");
    assert!(why.contains("paint the CFV"), "{why}");
    let (_, _, _, cfv) = rpar_core::scenario::reference_task().expect("task");
    app.world_mut().insert_resource(CfvVolume(cfv));
    app.update();
    assert_eq!(go(&mut app, Navigate::Next), Step::SelectConfigurations);
    // Plan needs a start and a goal.
    assert_eq!(go(&mut app, Navigate::Next), Step::SelectConfigurations);
    app.world_mut()
        .write_message(SelectCommand::Take(Role::Start, a));
    app.world_mut()
        .write_message(SelectCommand::Take(Role::Goal, b));
    app.update();
    assert_eq!(go(&mut app, Navigate::Next), Step::Plan);
    // Simulate needs a plan; back always works.
    assert_eq!(go(&mut app, Navigate::Goto(Step::Simulate)), Step::Plan);
    assert_eq!(go(&mut app, Navigate::Back), Step::SelectConfigurations);
    assert_eq!(
        go(&mut app, Navigate::Goto(Step::Familiarise)),
        Step::Familiarise
    );
    // Class II starts at the demonstrations.
    assert_eq!(
        go(&mut app, Navigate::Follow(Methodology::ClassII)),
        Step::Demonstrate
    );
    assert_eq!(
        go(&mut app, Navigate::Next),
        Step::Demonstrate,
        "learning needs two demonstrations"
    );
}

/// Points of a 20 cm arc in the base frame, `n` of them, from `s0` to `s1` of the way.
fn arc(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64;
            let a = -0.5 + u;
            [0.45 + 0.2 * a.sin(), 0.2 * (1.0 - a.cos()) - 0.05, 0.25]
        })
        .collect()
}

#[test]
fn recorded_demonstrations_learn_a_curve_with_live_evidence_figures() {
    let mut app = full_app("irb120");
    let mut cam = FakeCamera::default();
    app.world_mut()
        .write_message(Navigate::Follow(Methodology::ClassII));
    cam.frames(&mut app, 3, &sees([0.45, -0.05, 0.25]));
    assert_eq!(
        *app.world().resource::<State<Step>>().get(),
        Step::Demonstrate
    );
    for pass in 0..3 {
        app.world_mut()
            .write_message(LatchProbeAction::<Record>::new(true));
        let mut pts = arc(80);
        if pass == 1 {
            pts.reverse();
        }
        for (i, p) in pts.iter().enumerate() {
            // A small, different wobble per pass.
            let w = 0.0005 * ((i * (pass + 2)) as f64).sin();
            cam.frame(&mut app, &sees([p[0], p[1], p[2] + w]));
        }
        app.world_mut()
            .write_message(LatchProbeAction::<Record>::new(false));
        cam.frame(&mut app, &sees([0.45, -0.05, 0.3]));
        let trace = harness::single::<rpar_curves::DemoTrace, rpar_curves::DemoTrace>(&mut app);
        assert!(!trace.recording);
        assert!(trace.points.len() >= 70, "{} points", trace.points.len());
        app.world_mut()
            .write_message(rpar_curves::DemoCommand::Accept);
        cam.frame(&mut app, &sees([0.45, -0.05, 0.3]));
    }
    // One more trace, rejected; then leave the step with a trace open: it goes with the step.
    app.world_mut()
        .write_message(LatchProbeAction::<Record>::new(true));
    for p in arc(20) {
        cam.frame(&mut app, &sees(p));
    }
    app.world_mut()
        .write_message(LatchProbeAction::<Record>::new(false));
    cam.frame(&mut app, &sees([0.45, -0.05, 0.3]));
    app.world_mut()
        .write_message(rpar_curves::DemoCommand::Reject);
    cam.frame(&mut app, &sees([0.45, -0.05, 0.3]));
    app.world_mut()
        .write_message(LatchProbeAction::<Record>::new(true));
    for p in arc(15) {
        cam.frame(&mut app, &sees(p));
    }
    let demos = app
        .world()
        .resource::<rpar_curves::Demonstrations>()
        .clone();
    assert_eq!(demos.demos.len(), 3);
    app.world_mut().write_message(Navigate::Next);
    cam.frames(&mut app, 2, &sees([0.45, -0.05, 0.3]));
    assert_eq!(
        *app.world().resource::<State<Step>>().get(),
        Step::LearnCurve
    );
    {
        let w = app.world_mut();
        assert_eq!(
            w.query::<&rpar_curves::DemoTrace>().iter(w).count(),
            0,
            "the open trace was scoped to the demonstrate step"
        );
    }
    assert!(!app.world().resource::<ProbeAction<Record>>().active);
    assert!(
        !app.world().resource::<ProbeAction<Record>>().latched,
        "recording stops with the step"
    );
    // Learn: a job, then a curve entity with its geometry and the live history.
    app.world_mut()
        .write_message(rpar_curves::CurveCommand::Learn);
    app.update();
    let e = app
        .world()
        .resource::<rpar_curves::CurrentCurve>()
        .entity
        .expect("curve entity");
    assert!(
        app.world().get::<rpar_curves::LearnJob>(e).is_some()
            || app.world().get::<rpar_curves::LearnedPath>(e).is_some(),
        "the request became a job"
    );
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<rpar_curves::LearnedPath>(e)
        .is_some()));
    app.update();
    let learned = app
        .world()
        .get::<rpar_curves::LearnedPath>(e)
        .expect("learned")
        .clone();
    let history = app
        .world()
        .get::<rpar_curves::LearnHistory>(e)
        .expect("history")
        .clone();
    assert!(history.0.len() >= 2, "live rows: {}", history.0.len());
    assert!(
        history
            .0
            .iter()
            .all(|r| r.alpha > 0.0 && r.beta > 0.0 && r.gamma > 0.0)
    );
    let last = history.0.last().expect("row");
    assert!((last.sse - learned.report.iterations.last().expect("it").sse).abs() < 1e-12);
    // The learned curve lies on the traced arc within a millimetre.
    let truth: Vec<Vector3<f64>> = arc(2000).into_iter().map(Vector3::from).collect();
    let geo = app
        .world()
        .get::<rpar_curves::CurveGeometry>(e)
        .expect("geometry")
        .clone();
    for p in &geo.points {
        let d = truth
            .iter()
            .map(|t| (t - p).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(d < 1e-3, "{:.2} mm off the arc", d * 1e3);
    }
    assert!(app.world().resource::<WorkflowFacts>().learned);
}

#[test]
fn a_saved_session_loads_back_the_same() {
    let (mut app, scene) = scene_app("scenes/pick_place_full.ron");
    // The scene came in: its CFV and its first task's configurations.
    let cfv = app.world().resource::<CfvVolume>().0.clone();
    assert_eq!(cfv.len(), scene.cfv.len());
    let sel = app.world().resource::<Selection>().clone();
    let qs = &scene.tasks[0].1;
    assert_eq!(sel.start, Some(qs[0]));
    assert_eq!(sel.goal, Some(qs[qs.len() - 1]));
    // Change things: a smaller brush, an extra sphere, a demonstration; a loaded path.
    app.world_mut().resource_mut::<rpar_cfv::Brush>().radius = 0.05;
    app.world_mut()
        .resource_mut::<CfvVolume>()
        .0
        .paint_sample(Vector3::new(0.1, 0.6, 0.9), 0.04);
    app.world_mut()
        .resource_mut::<rpar_curves::Demonstrations>()
        .push(arc(30).into_iter().map(Vector3::from).collect());
    let robot = harness::single::<Robot, Robot>(&mut app).model;
    let tr = Trajectory::new(
        "task",
        &robot,
        &[0.0, 0.5, 1.0],
        &[qs[0], (qs[0] + qs[1]) / 2.0, qs[1]],
    )
    .expect("trajectory");
    let e = app.world_mut().spawn(tr.clone()).id();
    app.world_mut().insert_resource(CurrentPlan(Some(e)));
    app.world_mut().write_message(Navigate::Next);
    app.update();
    app.update();
    let dir = std::env::temp_dir().join(format!("rpar-session-{}", std::process::id()));
    let path = dir.join("mine.ron");
    app.world_mut()
        .write_message(rpar_schedule::SessionCommand::Save(path.clone()));
    app.update();
    let status = app
        .world()
        .resource::<rpar_schedule::SessionStatus>()
        .clone();
    assert!(
        matches!(status.message, Some(Notice::Done(_))),
        "{:?}",
        status.message
    );
    for f in [
        "mine.ron",
        "mine.cfv.json",
        "mine.demos.csv",
        "mine.plan.csv",
    ] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    let saved_cfv = app.world().resource::<CfvVolume>().0.clone();
    // A new app opened on the saved file has it all back.
    let (mut app2, _) = scene_app(path.to_str().expect("path"));
    app2.update();
    let cfv2 = app2.world().resource::<CfvVolume>().0.clone();
    assert_eq!(cfv2.len(), saved_cfv.len());
    for (s, t) in cfv2.spheres().iter().zip(saved_cfv.spheres()) {
        assert!((s.center - t.center).norm() < 1e-9 && (s.radius - t.radius).abs() < 1e-9);
    }
    let sel2 = app2.world().resource::<Selection>().clone();
    assert!((sel2.start.expect("start") - sel.start.expect("start")).norm() < 1e-9);
    assert!((sel2.goal.expect("goal") - sel.goal.expect("goal")).norm() < 1e-9);
    assert_eq!(sel2.intermediates.len(), sel.intermediates.len());
    let d2 = app2
        .world()
        .resource::<rpar_curves::Demonstrations>()
        .clone();
    assert_eq!(d2.demos.len(), 1);
    assert_eq!(d2.demos[0].points.len(), 30);
    assert_eq!(app2.world().resource::<rpar_cfv::Brush>().radius, 0.05);
    assert_eq!(
        *app2.world().resource::<State<Step>>().get(),
        Step::PaintCfv
    );
    let e2 = app2
        .world()
        .resource::<CurrentPlan>()
        .0
        .expect("loaded path");
    let tr2 = app2
        .world()
        .get::<Trajectory>(e2)
        .expect("trajectory")
        .clone();
    assert_eq!(tr2.t, tr.t);
    for (a, b) in tr2.q.iter().zip(&tr.q) {
        assert!((a - b).norm() < 1e-12);
    }
    assert!(app2.world().resource::<WorkflowFacts>().planned);
    // A broken session file is refused with its name and the field, and changes nothing.
    let bad = dir.join("bad.ron");
    let text = std::fs::read_to_string(&path).expect("read");
    std::fs::write(
        &bad,
        text.replace("step: \"paint_cfv\"", "step: \"painting\""),
    )
    .expect("write");
    app2.world_mut()
        .write_message(rpar_schedule::SessionCommand::Load(bad.clone()));
    app2.update();
    let status = app2.world().resource::<rpar_schedule::SessionStatus>();
    let Some(Notice::Failed(msg)) = status.message.clone() else {
        panic!("refused: {:?}", status.message);
    };
    assert!(
        msg.contains("bad.ron") && msg.contains("session.step"),
        "{msg}"
    );
    assert_eq!(
        app2.world().resource::<CfvVolume>().0.len(),
        saved_cfv.len()
    );
    // The saved session is an ordinary scene: `rpar run` replays its task headlessly.
    let out = dir.join("run");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_rpar"))
        .args(["run", path.to_str().expect("path"), "--out"])
        .arg(&out)
        .output()
        .expect("run rpar");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    assert_eq!(report["tasks"][0]["name"], "task", "{report}");
    assert_eq!(report["tasks"][0]["status"], "found", "{report}");
    assert!(out.join("path_task.csv").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Asks the workflow to move and lets the state change apply; the step it is at.
fn go(app: &mut App, to: Navigate) -> Step {
    app.world_mut().write_message(to);
    app.update();
    app.update();
    *app.world().resource::<State<Step>>().get()
}

/// An app on a scene through the session plugin, as the window opens it.
fn scene_app(path: &str) -> (App, rpar_scene::Scene) {
    harness::scene_app_with(path, |_| {})
}

#[test]
fn the_class_ii_steps_learn_orient_follow_and_play_the_seam() {
    let (mut app, scene) = scene_app("scenes/curve_sheet_full.ron");
    let step = |app: &App| *app.world().resource::<State<Step>>().get();
    assert_eq!(
        step(&app),
        Step::Demonstrate,
        "a curve scene opens in Class II"
    );
    assert_eq!(
        app.world()
            .resource::<rpar_curves::Demonstrations>()
            .demos
            .len(),
        scene.curves[0].1.len()
    );
    assert_eq!(go(&mut app, Navigate::Next), Step::LearnCurve);
    // Orienting before learning is refused.
    assert_eq!(
        go(&mut app, Navigate::Goto(Step::SetOrientation)),
        Step::LearnCurve
    );
    app.world_mut()
        .write_message(rpar_curves::CurveCommand::Learn);
    app.update();
    let e = app
        .world()
        .resource::<rpar_curves::CurrentCurve>()
        .entity
        .expect("curve");
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<rpar_curves::CurveGeometry>(e)
        .is_some()));
    // The scene's follow spec gave the start orientation; the steps now open.
    assert_eq!(
        go(&mut app, Navigate::Goto(Step::SetOrientation)),
        Step::SetOrientation
    );
    assert_eq!(go(&mut app, Navigate::Next), Step::FollowCurve);
    app.world_mut()
        .write_message(rpar_curves::CurveCommand::Follow);
    app.update();
    // The request became a job (which may already have finished on the task pool).
    assert!(
        app.world().get::<rpar_curves::FollowJob>(e).is_some()
            || app.world().get::<rpar_curves::FollowedPath>(e).is_some()
    );
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<rpar_curves::FollowedPath>(e)
        .is_some()));
    app.update();
    let followed = app
        .world()
        .get::<rpar_curves::FollowedPath>(e)
        .expect("followed")
        .clone();
    let geo = app
        .world()
        .get::<rpar_curves::CurveGeometry>(e)
        .expect("geometry")
        .clone();
    assert!(
        followed.outcome.q.len() > 100,
        "{} samples",
        followed.outcome.q.len()
    );
    // Every sample inside the CFV, the far end of the end-effector on the learned curve.
    let cfv = app.world().resource::<CfvVolume>().0.clone();
    let v = rpar_core::validity::Validator::new(
        &followed.robot,
        &cfv,
        &[],
        rpar_core::validity::CheckSettings::default(),
    );
    let ee = &followed.robot.end_effector;
    for (i, q) in followed.outcome.q.iter().enumerate() {
        assert!(v.check(q).is_ok(), "sample {i} leaves the CFV");
        let tip = followed.robot.end_effector_pose(q) * nalgebra::Point3::new(0.0, 0.0, ee.length);
        let d = geo
            .points
            .iter()
            .map(|p| (p - tip.coords).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(d < 1e-3, "sample {i}: tip {:.2} mm off the curve", d * 1e3);
    }
    // The failure the user sees: roll 0 fails somewhere on the curve, and the roll used fixes it.
    let (fail, roll, fixed) =
        rpar_curves::session::first_failure(Some(&followed), None).expect("roll 0 fails");
    assert_eq!(roll, 0.0);
    assert_eq!(fixed, Some(followed.outcome.roll));
    assert!(fail.index < followed.outcome.q.len());
    let on_curve = geo
        .points
        .iter()
        .map(|p| (p - fail.point).norm())
        .fold(f64::INFINITY, f64::min);
    assert!(on_curve < 0.01, "the failure is marked on the curve");
    // The follow path plays at once.
    let pb = app.world().resource::<Playback>().clone();
    assert_eq!(pb.source, Some(e));
    assert!(pb.playing);
    let tr = app
        .world()
        .get::<Trajectory>(e)
        .expect("trajectory")
        .clone();
    assert_eq!(tr.q.len(), followed.outcome.q.len());
    let q = harness::single::<JointState, Robot>(&mut app).q;
    assert!((q - tr.at(pb.time)).norm() < 1e-9);
}

/// Load brings the scene's robot library and mount with it: a scene whose robot comes from a
/// robot file of its own (not in the window's library) and stands somewhere else loads with that
/// robot, standing there.
#[test]
fn a_loaded_scene_brings_its_robot_files_and_its_mount() {
    let (mut app, _) = scene_app("scenes/default.ron");
    let dir = crate::common::tmp("workflow", "own_robot");
    std::fs::create_dir_all(&dir).expect("dir");
    let puma = rpar_core::robot::builtin_source("puma560")
        .expect("built-in")
        .replace("name: \"puma560\"", "name: \"cell_puma\"");
    std::fs::write(dir.join("cell_puma.ron"), puma).expect("write");
    let scene = rpar_scene::Scene::load(std::path::Path::new("scenes/default.ron")).expect("scene");
    let mut file = scene.file.rebased(&scene.dir);
    file.robot_files = vec![dir.join("cell_puma.ron").display().to_string()];
    file.robot.name = "cell_puma".into();
    file.robot.start_deg = None;
    file.robot.mount = Some(rpar_scene::PoseSpec {
        xyz: [0.05, -0.1, 0.0],
        rpy_deg: [0.0, 0.0, 30.0],
    });
    let path = dir.join("own.ron");
    std::fs::write(
        &path,
        ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default()).expect("ron"),
    )
    .expect("write");
    app.world_mut()
        .write_message(rpar_schedule::SessionCommand::Load(path));
    let mount = rpar_core::pose::from_xyz_rpy([0.05, -0.1, 0.0], [0.0, 0.0, 30f64.to_radians()]);
    assert!(harness::run_until(&mut app, |app| {
        let w = app.world_mut();
        w.query::<&Robot>().single(w).is_ok_and(|r| {
            r.model.name == "cell_puma"
                && rpar_core::pose::distance(&r.model.mount, &mount).0 < 1e-9
        })
    }));
}

/// Load starts the scene's own camera and marker map: from the default bench (single-marker
/// base), a Load of the base-board scene stops the old synthetic camera, tracks with the new
/// one, and the map's board is a marker of the window, its base seen again.
#[test]
fn a_loaded_scene_brings_its_camera_and_its_marker_map() {
    use rpar_markers::{Marker, WorldState};
    let scene = rpar_scene::Scene::load(std::path::Path::new("scenes/default.ron")).expect("scene");
    let mut app = rpar::app::build(&scene, rpar::app::Mode::Headless);
    app.finish();
    app.cleanup();
    let tracking = |app: &mut App| {
        app.world().resource::<WorldState>().camera_t_base.is_some()
            && !app.world().resource::<WorldState>().base_frozen
    };
    assert!(
        harness::run_until(&mut app, tracking),
        "the default bench tracks"
    );
    let before = app
        .world()
        .resource::<rpar_camera::CameraStatus>()
        .source
        .clone();
    let ids = |app: &mut App| {
        let w = app.world_mut();
        let mut v: Vec<u32> = w.query::<&Marker>().iter(w).map(|m| m.id).collect();
        v.sort_unstable();
        v
    };
    assert!(!ids(&mut app).contains(&100));
    app.world_mut()
        .write_message(rpar_schedule::SessionCommand::Load(
            "scenes/board_base.ron".into(),
        ));
    assert!(
        harness::run_until(&mut app, |app| ids(app).contains(&100)),
        "the board is a marker now: {:?}",
        ids(&mut app)
    );
    // Tracking again means the new camera: the old one draws no board, and the new map's base
    // is the board.
    assert!(
        harness::run_until(&mut app, tracking),
        "the board scene tracks"
    );
    let status = app.world().resource::<rpar_camera::CameraStatus>();
    assert!(status.error.is_none(), "{:?}", status.error);
    assert!(status.frames > 0);
    let board = app.world().resource::<rpar_markers::TrackingConfig>();
    assert_eq!(board.map.base_id(), Some(100));
    println!("camera before: {before}; after: {}", status.source);
}
