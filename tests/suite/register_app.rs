//! Registering the real robot in the app, from the synthetic camera: a marker is fixed to the
//! flange of a "real" PUMA whose true mount is offset from B by (30 mm, −20 mm, 5 mm, 3° yaw).
//! At each of its poses the camera renders the marker where that robot puts it, OpenCV finds it,
//! and the pair (the joints as the pendant shows them, the tracked marker) is recorded through
//! the registration tool's messages. Solve and Accept put the virtual robot on the recovered
//! mount; the selection is re-checked, and a scene task plans on the new mount.

use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy::state::app::StatesPlugin;
use bevy::time::TimeUpdateStrategy;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rpar_camera::PlaceMarker;
use rpar_core::pose::{distance, from_xyz_rpy};
use rpar_core::rng::SplitMix64;
use rpar_core::tracking::{MarkerRole, MarkerStatus};
use rpar_core::{Pose, RobotModel};
use rpar_markers::{Marker, MarkerState};
use rpar_planner::{PlanRequest, PlannedPath, Role, SelectCommand, Selection};
use rpar_robot::{RegisterCommand, Robot, RobotRegistration};
use rpar_scene::{BenchMarker, CameraConfig, PoseSpec, Scene};
use rpar_schedule::Notice;

use crate::common::tmp;
use crate::harness;

const WRIST: u32 = 3;

fn true_mount() -> Pose {
    from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 3f64.to_radians()])
}

/// The marker on the flange: 6 cm out along the flange's z, face outwards.
fn marker_in_flange() -> Pose {
    from_xyz_rpy([0.0, 0.0, 0.06], [0.0, 0.0, 0.3])
}

/// Fig. 14's scene seen from 1.5 m, with an 8 cm wrist marker on the bench for the flange.
fn scene() -> Scene {
    let base = Scene::load(std::path::Path::new("scenes/pick_place_full.ron")).expect("Fig. 14");
    let mut file = base.file.rebased(&base.dir);
    let map = tmp("register_app", "map.ron");
    std::fs::write(
        &map,
        r#"(dictionary: "DICT_4X4_50", markers: [
            (id: 0, role: base, size: 0.15),
            (id: 1, role: probe, size: 0.08, tip: (0.0, 0.0, -0.10)),
            (id: 3, role: wrist, size: 0.08),
        ])"#,
    )
    .expect("map");
    file.markers = map.to_string_lossy().into_owned();
    let CameraConfig::Synthetic(bench) = &mut file.camera else {
        panic!("Fig. 14 has a synthetic camera");
    };
    // Frames as fast as the app takes them: the test waits for frames, not for the clock.
    bench.realtime = false;
    bench.eye = [0.5, -0.3, 0.9];
    bench.target = [0.25, 0.0, 0.1];
    bench.probe = PoseSpec {
        xyz: [1.5, 1.5, -1.0],
        rpy_deg: [0.0, 0.0, 0.0],
    };
    bench.extra_markers.push(BenchMarker {
        id: WRIST,
        pose: PoseSpec {
            xyz: [0.4, 0.0, 0.3],
            rpy_deg: [0.0, 0.0, 0.0],
        },
    });
    let path = tmp("register_app", "scene.ron");
    let text = ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default()).expect("ron");
    std::fs::write(&path, text).expect("scene");
    Scene::load(&path).expect("the test scene loads")
}

fn app(scene: &Scene) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, StatesPlugin, TransformPlugin));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        harness::DT,
    )));
    rpar::app::insert_scene(&mut app, scene);
    rpar::app::add_logic(&mut app);
    app.insert_resource(rpar_cfv::CfvVolume(scene.cfv.clone()));
    harness::start(&mut app);
    app
}

fn wrist(app: &mut App) -> MarkerState {
    let w = app.world_mut();
    let mut q = w.query::<(&Marker, &MarkerState)>();
    q.iter(w)
        .find(|(m, _)| m.role == MarkerRole::Wrist)
        .map(|(_, s)| *s)
        .expect("the wrist marker")
}

/// Runs the app until the camera worker has delivered `frames` more frames (it renders and
/// detects on its own thread; the scene's camera is unpaced).
fn run_frames(app: &mut App, frames: u64) {
    let status = |app: &App| app.world().resource::<rpar_camera::CameraStatus>().frames;
    let (f0, t0) = (status(app), Instant::now());
    while status(app) < f0 + frames {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the camera delivered {} of {frames} frames in 30 s",
            status(app) - f0
        );
        app.update();
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Marker poses facing the camera, turned up to 30° about random axes, and the real robot's
/// joints that put the marker there.
fn real_poses(n: usize) -> Vec<(rpar_core::Joints, Pose)> {
    let mut flange = RobotModel::load("puma560").expect("puma");
    flange.mount = Pose::identity();
    flange.tool = Pose::identity();
    let eye = Vector3::new(0.5, -0.3, 0.9);
    let mut rng = SplitMix64::new(12);
    let mut out = Vec::new();
    while out.len() < n {
        let p = Vector3::new(
            rng.range(0.3, 0.55),
            rng.range(-0.25, 0.2),
            rng.range(0.2, 0.45),
        );
        let face =
            UnitQuaternion::rotation_between(&Vector3::z(), &(eye - p)).expect("a direction");
        let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        let turn = UnitQuaternion::from_scaled_axis(axis * rng.range(10.0, 30.0).to_radians());
        let b_t_marker = Pose::from_parts(Translation3::from(p), turn * face);
        let base_t_flange = true_mount().inverse() * b_t_marker * marker_in_flange().inverse();
        if let Some(s) = flange
            .ik(&base_t_flange, &flange.home)
            .ok()
            .and_then(|s| s.into_iter().next())
        {
            out.push((s.q, b_t_marker));
        }
    }
    out
}

#[test]
fn the_app_registers_the_robot_from_the_synthetic_camera_and_plans_on_the_new_mount() {
    let scene = scene();
    let mut app = app(&scene);
    run_frames(&mut app, 15);
    // A start selected on the old mount, to be re-checked on the new one.
    let (_, configs) = &scene.tasks[0];
    app.world_mut()
        .write_message(SelectCommand::Take(Role::Start, configs[0]));
    app.update();
    // The real robot visits poses; one whose marker the camera cannot see is passed over, as a
    // user would.
    let mut recorded = 0;
    for (q, b_t_marker) in real_poses(20) {
        app.world_mut().write_message(PlaceMarker {
            id: WRIST,
            base_t_marker: b_t_marker,
        });
        run_frames(&mut app, 18);
        let seen = wrist(&mut app);
        let Some(observed) = seen
            .base_t_marker
            .filter(|_| seen.status == MarkerStatus::Seen)
        else {
            continue;
        };
        let (dp, _) = distance(&observed, &b_t_marker);
        assert!(dp < 0.02, "the flange marker tracked within 2 cm: {dp}");
        app.world_mut()
            .write_message(RegisterCommand::Record { q, observed });
        app.update();
        recorded += 1;
    }
    assert!(recorded >= 12, "{recorded} poses seen");
    // The frame the app calls B is the base marker as tracked; its own error is what a single
    // marker gives at this distance (the board issue's business), measured here from the truth.
    let tracked_b = {
        let w = app.world_mut();
        let mut q = w.query::<(&Marker, &MarkerState)>();
        q.iter(w)
            .find(|(m, _)| m.role == MarkerRole::Base)
            .and_then(|(_, s)| s.camera_t_marker)
            .expect("the base marker is tracked")
    };
    let CameraConfig::Synthetic(bench) = &scene.file.camera else {
        panic!("synthetic");
    };
    let camera_t_b = bench.base_t_camera().expect("camera").inverse();
    let tracked_t_true = tracked_b.inverse() * camera_t_b;
    let (b_mm, b_rad) = distance(&tracked_t_true, &Pose::identity());
    app.world_mut().write_message(RegisterCommand::Solve);
    app.update();
    app.world_mut().write_message(RegisterCommand::Accept);
    app.update();
    let reg = app.world().resource::<RobotRegistration>().clone();
    assert_eq!(reg.pairs.len(), recorded);
    let accepted = reg
        .accepted
        .clone()
        .unwrap_or_else(|| panic!("accepted: {:?}", reg.message));
    // In the frame the app works in, the tracked B: within 2 mm and 0.2°.
    let (dp, da) = distance(&accepted.mount, &(tracked_t_true * true_mount()));
    eprintln!(
        "mount: {:.2} mm, {:.3}° from the truth in the tracked B ({:.2} mm RMS, σ {:.2} mm); B itself is {:.2} mm, {:.3}° off",
        dp * 1e3,
        da.to_degrees(),
        accepted.rms_mm,
        accepted.sigma_mm,
        b_mm * 1e3,
        b_rad.to_degrees()
    );
    assert!(
        dp * 1e3 < 2.0 && da.to_degrees() < 0.2,
        "mount in the tracked B"
    );
    // The base marker's own error is part of the budget: bounded here at 1 mm and 0.1° (a
    // 15 cm marker at 1.1 m; README's registration section states it).
    assert!(
        b_mm * 1e3 < 1.0 && b_rad.to_degrees() < 0.1,
        "B tracked {:.2} mm, {:.3}° off",
        b_mm * 1e3,
        b_rad.to_degrees()
    );
    // Against the true mount, whatever B's error: within 2 mm and 0.2°.
    let (tp, ta) = distance(&accepted.mount, &true_mount());
    eprintln!(
        "against the true mount: {:.2} mm, {:.3}°",
        tp * 1e3,
        ta.to_degrees()
    );
    assert!(
        tp * 1e3 < 2.0 && ta.to_degrees() < 0.2,
        "against the true mount: {:.2} mm, {:.3}°",
        tp * 1e3,
        ta.to_degrees()
    );
    let robot = {
        let w = app.world_mut();
        let mut q = w.query::<&Robot>();
        q.single(w).expect("one robot").model.clone()
    };
    assert_eq!(
        robot.mount, accepted.mount,
        "the robot stands on the new mount"
    );
    app.update();
    let message = app.world().resource::<Selection>().message.clone();
    assert!(
        message.as_ref().is_some_and(|m| match m {
            Notice::Done(t) | Notice::Failed(t) => t.contains("new mount"),
        }),
        "the selection was re-checked: {message:?}"
    );
    // The scene's task, its tool poses solved again for the registered robot, plans there.
    let rescene = {
        let mut moved = scene.clone();
        moved.robot.mount = accepted.mount;
        moved
    };
    let spec = &rescene.file.tasks[0];
    let mut seed = rescene.start;
    let mut qs = Vec::new();
    for c in &spec.configurations {
        let rpar_scene::ConfigSpec::Pose { xyz, rpy_deg, .. } = c else {
            panic!("Fig. 14's task is given as tool poses");
        };
        let target = PoseSpec {
            xyz: *xyz,
            rpy_deg: *rpy_deg,
        }
        .pose();
        let q = robot
            .ik(&target, &seed)
            .ok()
            .and_then(|s| s.into_iter().next())
            .expect("reachable on the new mount")
            .q;
        seed = q;
        qs.push(q);
    }
    assert!(
        (qs[0] - configs[0]).norm() > 1e-3,
        "the solution moved with the mount"
    );
    let e = app
        .world_mut()
        .spawn(PlanRequest {
            name: "transfer".into(),
            configurations: qs,
            settings: spec.settings.clone(),
        })
        .id();
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<PlannedPath>(e)
        .is_some()));
    // The plan stands at the accepted mount: its robot is bolted there, and its path starts and
    // ends at the task's tool poses in B through that mount (on the old one the same joints
    // would put the tool elsewhere).
    let planned = app.world().get::<PlannedPath>(e).expect("planned").clone();
    assert_eq!(
        planned.robot.mount, accepted.mount,
        "planned on the accepted mount"
    );
    let ends = [
        planned.plan.timed.q.first().copied().expect("a start"),
        planned.plan.timed.q.last().copied().expect("an end"),
    ];
    let targets = [
        &spec.configurations[0],
        &spec.configurations[spec.configurations.len() - 1],
    ];
    for (q, c) in ends.iter().zip(targets) {
        let rpar_scene::ConfigSpec::Pose { xyz, rpy_deg, .. } = c else {
            panic!("tool poses");
        };
        let target = PoseSpec {
            xyz: *xyz,
            rpy_deg: *rpy_deg,
        }
        .pose();
        let (p, a) = distance(&planned.robot.fk(q), &target);
        assert!(
            p < 1e-6 && a < 1e-6,
            "the path's end is the task's pose: {p} m, {a} rad"
        );
        let mut old = planned.robot.clone();
        old.mount = scene.robot.mount;
        let (p_old, _) = distance(&old.fk(q), &target);
        assert!(
            p_old > 1e-3,
            "on the old mount the tool would be {p_old} m away"
        );
    }
}
