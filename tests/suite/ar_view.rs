//! The AR view's logic under headless schedules (`MinimalPlugins`, manual time): detections
//! move `Marker` entities, a stale marker holds and then returns without a jump, the world
//! freezes when B is lost, the probe drives the robot through IK, an unreachable pose is refused
//! and flagged, and robots can be swapped at the base.

use crate::harness;

use bevy::prelude::*;
use harness::{DT, FakeCamera, at};
use rpar_core::pose;
use rpar_core::teach::TeachState;
use rpar_core::tracking::{MarkerRole, MarkerStatus};
use rpar_markers::{Marker, MarkerState, ProbeState, WorldState};
use rpar_robot::{JointState, ProbeTool, Robot, RobotLink, RobotStatus, SelectRobot};

const BASE: u32 = 0;
const PROBE: u32 = 1;

fn marker_state(app: &mut App, id: u32) -> (MarkerState, Transform) {
    let world = app.world_mut();
    let mut q = world.query::<(&Marker, &MarkerState, &Transform)>();
    q.iter(world)
        .find(|(m, _, _)| m.id == id)
        .map(|(_, s, t)| (*s, *t))
        .expect("marker entity")
}

#[test]
fn detections_move_marker_entities_into_the_base_frame() {
    let mut app = harness::app("irb120");
    let mut cam = FakeCamera::default();
    let probe = at([0.3, -0.1, 0.35], [10.0, -5.0, 30.0]);
    cam.frames(
        &mut app,
        3,
        &[(BASE, at([0.0; 3], [0.0; 3])), (PROBE, probe)],
    );
    let (s, tf) = marker_state(&mut app, PROBE);
    assert_eq!(s.status, MarkerStatus::Seen);
    let (dp, da) = pose::distance(&s.base_t_marker.expect("posed"), &probe);
    assert!(dp < 1e-9 && da < 1e-9, "{dp} {da}");
    let t = tf.translation;
    assert!((t - Vec3::new(0.3, -0.1, 0.35)).length() < 1e-5, "{t}");
    let (b, _) = marker_state(&mut app, BASE);
    assert_eq!(b.status, MarkerStatus::Seen);
    let w = *app.world().resource::<WorldState>();
    assert!(!w.base_frozen);
    let (dp, _) = pose::distance(&w.camera_t_base.expect("base"), &cam.camera_t_base);
    assert!(dp < 1e-9);
    // The tip is where the map's offset puts it.
    let p = *app.world().resource::<ProbeState>();
    let tip = probe * nalgebra::Point3::new(0.0, 0.0, -0.10);
    assert!((p.tip.expect("tip") - tip.coords).norm() < 1e-9);
}

#[test]
fn a_stale_marker_holds_its_pose_then_returns_without_a_jump() {
    let mut app = harness::app("irb120");
    let mut cam = FakeCamera::default();
    let base = (BASE, at([0.0; 3], [0.0; 3]));
    let p1 = at([0.3, 0.0, 0.35], [0.0, 0.0, 0.0]);
    cam.frames(&mut app, 10, &[base, (PROBE, p1)]);
    // Hidden for 0.3 s: stale, same pose.
    cam.frames(&mut app, 9, &[base]);
    let (s, _) = marker_state(&mut app, PROBE);
    let MarkerStatus::Stale { age } = s.status else {
        panic!("{:?}", s.status);
    };
    assert!((age - 9.0 * DT).abs() < 1e-9, "{age}");
    let held = |s: &MarkerState| pose::distance(&s.base_t_marker.expect("held"), &p1);
    assert!(held(&s).0 < 1e-9 && held(&s).1 < 1e-9);
    // Hidden past the 0.5 s timeout: lost, pose still held.
    cam.frames(&mut app, 10, &[base]);
    let (s, _) = marker_state(&mut app, PROBE);
    assert!(
        matches!(s.status, MarkerStatus::Lost { .. }),
        "{:?}",
        s.status
    );
    assert!(held(&s).0 < 1e-9 && held(&s).1 < 1e-9);
    // It comes back 6 cm away: the output blends over, never jumping.
    let p2 = at([0.36, 0.0, 0.35], [0.0, 0.0, 0.0]);
    let mut last = 0.3;
    let mut max_step: f64 = 0.0;
    for _ in 0..30 {
        cam.frame(&mut app, &[base, (PROBE, p2)]);
        let (s, _) = marker_state(&mut app, PROBE);
        let x = s.base_t_marker.expect("pose").translation.x;
        max_step = max_step.max((x - last).abs());
        last = x;
    }
    assert!(
        max_step < 0.012,
        "largest step {max_step} m of a 0.06 m return"
    );
    assert!((last - 0.36).abs() < 1e-6, "{last}");
}

#[test]
fn losing_the_base_freezes_the_world_and_says_so() {
    let mut app = harness::app("irb120");
    let mut cam = FakeCamera::default();
    let base = (BASE, at([0.0; 3], [0.0; 3]));
    cam.frames(&mut app, 5, &[base]);
    let before = app.world().resource::<WorldState>().camera_t_base;
    // The camera is bumped while B is hidden: the world must not move.
    cam.camera_t_base = at([0.05, 0.0, 0.0], [0.0, 3.0, 0.0]) * cam.camera_t_base;
    cam.frames(&mut app, 5, &[(PROBE, at([0.3, 0.0, 0.3], [0.0; 3]))]);
    let w = *app.world().resource::<WorldState>();
    assert!(w.base_frozen);
    assert_eq!(w.camera_t_base, before);
    cam.frames(&mut app, 2, &[base]);
    assert!(!app.world().resource::<WorldState>().base_frozen);
}

fn robot_state(app: &mut App) -> (Robot, JointState, RobotStatus) {
    let world = app.world_mut();
    let mut q = world.query::<(&Robot, &JointState, &RobotStatus)>();
    let (r, j, s) = q.single(world).expect("one robot");
    (r.clone(), *j, s.clone())
}

#[test]
fn probe_poses_move_the_robot_through_ik() {
    let mut app = harness::app("irb120");
    let mut cam = FakeCamera::default();
    let base = (BASE, at([0.0; 3], [0.0; 3]));
    // Marker face up at 0.40 m: the tool 10 cm below it, pointing down.
    let probe = at([0.35, 0.05, 0.40], [0.0, 0.0, 15.0]);
    cam.frames(&mut app, 60, &[base, (PROBE, probe)]);
    let (robot, joints, status) = robot_state(&mut app);
    assert_eq!(status.state, TeachState::Tracking);
    let tool = *app.world().resource::<ProbeTool>();
    let target = probe * tool.probe_t_tool;
    let (dp, da) = pose::distance(&robot.model.fk(&joints.q), &target);
    assert!(dp < 1e-6 && da < 1e-6, "{dp} {da}");
    // The tool points down.
    assert!(pose::z_axis(&target).z < -0.999);
    // Link entities follow FK.
    let frames = robot.model.fk_frames(&joints.q);
    let world = app.world_mut();
    let mut q = world.query::<(&RobotLink, &Transform)>();
    let mut n = 0;
    for (link, tf) in q.iter(world) {
        let p = if link.frame == robot.model.tool_frame() {
            frames.tool
        } else {
            frames.links[link.frame]
        };
        let d = (tf.translation.as_dvec3()
            - bevy::math::DVec3::from_array(p.translation.vector.into()))
        .length();
        assert!(d < 1e-5, "frame {} off by {d}", link.frame);
        n += 1;
    }
    assert_eq!(n, 8);
}

#[test]
fn an_unreachable_probe_pose_leaves_the_robot_and_flags_it() {
    let mut app = harness::app("irb120");
    let mut cam = FakeCamera::default();
    let base = (BASE, at([0.0; 3], [0.0; 3]));
    cam.frames(
        &mut app,
        60,
        &[base, (PROBE, at([0.35, 0.0, 0.40], [0.0; 3]))],
    );
    let (_, before, _) = robot_state(&mut app);
    cam.frames(
        &mut app,
        5,
        &[base, (PROBE, at([1.6, 0.0, 0.40], [0.0; 3]))],
    );
    let (_, after, status) = robot_state(&mut app);
    assert_eq!(before, after);
    assert!(
        matches!(status.state, TeachState::OutOfReach { .. }),
        "{:?}",
        status.state
    );
    // Back in reach, it follows again.
    cam.frames(
        &mut app,
        60,
        &[base, (PROBE, at([0.30, 0.1, 0.40], [0.0; 3]))],
    );
    let (_, _, status) = robot_state(&mut app);
    assert_eq!(status.state, TeachState::Tracking);
}

#[test]
fn robots_can_be_swapped_at_the_same_base() {
    let mut app = harness::app("irb120");
    let mut cam = FakeCamera::default();
    let base = (BASE, at([0.0; 3], [0.0; 3]));
    let probe = at([0.40, 0.0, 0.45], [0.0; 3]);
    cam.frames(&mut app, 30, &[base, (PROBE, probe)]);
    app.world_mut().write_message(SelectRobot("kr6r900".into()));
    cam.frames(&mut app, 90, &[base, (PROBE, probe)]);
    let (robot, joints, status) = robot_state(&mut app);
    assert_eq!(robot.model.name, "kr6r900");
    assert_eq!(status.state, TeachState::Tracking, "{:?}", status.state);
    let tool = *app.world().resource::<ProbeTool>();
    let (dp, _) = pose::distance(&robot.model.fk(&joints.q), &(probe * tool.probe_t_tool));
    assert!(dp < 1e-6);
    let world = app.world_mut();
    assert_eq!(world.query::<&Robot>().iter(world).count(), 1);
    assert_eq!(world.query::<&RobotLink>().iter(world).count(), 8);
    let roles: Vec<MarkerRole> = world
        .query::<&Marker>()
        .iter(world)
        .map(|m| m.role)
        .collect();
    assert!(roles.contains(&MarkerRole::Probe));
}
