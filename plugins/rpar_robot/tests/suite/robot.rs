//! The robot plugin headless: the link frames it poses are the core's forward kinematics of
//! the joints it was asked for, the CFV's verdicts are kept on the robot, and the probe stops
//! driving the robot when told.

use bevy::prelude::*;
use rpar_core::validity::Invalid;
use rpar_core::{Joints, RobotModel};
use rpar_robot::{
    DriveByProbe, JointState, ProbeTool, Robot, RobotLink, SetJoints, VolumeCheck, VolumeVerdict,
};
use rpar_schedule::Step;
use rpar_schedule::testing::headless;

fn app() -> App {
    let mut app = headless();
    app.init_state::<Step>();
    rpar_robot::add_builtin_robot(&mut app, "irb120").expect("built-in");
    app.insert_resource(ProbeTool::at_tip(&nalgebra::Vector3::new(0.0, 0.0, 0.1)));
    app.update();
    app
}

fn robot(app: &mut App) -> (Entity, RobotModel, Joints) {
    let w = app.world_mut();
    let (e, r, j) = w
        .query::<(Entity, &Robot, &JointState)>()
        .single(w)
        .expect("one robot");
    (e, r.model.clone(), j.q)
}

#[test]
fn link_frames_are_the_cores_forward_kinematics() {
    let mut app = app();
    let q = Joints::from([0.3, -0.4, 0.5, 0.2, -0.6, 1.1]);
    app.world_mut().write_message(SetJoints(q));
    app.update();
    app.update();
    let (_, model, got) = robot(&mut app);
    assert_eq!(got, q);
    let frames = model.fk_frames(&q);
    let w = app.world_mut();
    let mut checked = 0;
    for (link, tf) in w.query::<(&RobotLink, &GlobalTransform)>().iter(w) {
        let f = if link.frame == model.tool_frame() {
            model.fk(&q)
        } else {
            frames.links[link.frame]
        };
        let p = f.translation.vector;
        let t = tf.translation();
        let d = ((f64::from(t.x) - p.x).powi(2)
            + (f64::from(t.y) - p.y).powi(2)
            + (f64::from(t.z) - p.z).powi(2))
        .sqrt();
        assert!(d < 1e-5, "frame {}: {d} m off", link.frame);
        checked += 1;
    }
    assert!(
        checked >= 8,
        "the base, six links and the tool, {checked} checked"
    );
}

#[test]
fn verdicts_are_kept_and_the_probe_drive_follows_the_message() {
    let mut app = app();
    let (e, _, _) = robot(&mut app);
    assert_eq!(app.world().get::<VolumeCheck>(e), Some(&VolumeCheck(None)));
    let why = Invalid::JointLimit {
        joint: 3,
        value: 4.0,
        limit: 3.0,
    };
    app.world_mut().write_message(VolumeVerdict {
        robot: e,
        verdict: Some(Err(why.clone())),
    });
    app.update();
    let check = app.world().get::<VolumeCheck>(e).expect("check");
    assert!(check.outside());
    assert_eq!(check.0, Some(Err(why)));
    assert!(app.world().resource::<ProbeTool>().drive);
    app.world_mut().write_message(DriveByProbe(false));
    app.update();
    assert!(!app.world().resource::<ProbeTool>().drive);
}
