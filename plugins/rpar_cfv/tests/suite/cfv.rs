//! The CFV plugin headless: a restored volume and brush are the plugin's, painting puts an
//! r0 = r − margins sphere (eq. (3)) on each uncovered probe-tip sample and none between them,
//! the workflow is told the sphere count, and the robot gets the core validator's verdict on
//! its configuration whenever the volume or the joints change.

use bevy::prelude::*;
use nalgebra::Vector3;
use rpar_cfv::{Brush, CfvCommand, CfvPlugin, CfvVolume};
use rpar_core::cfv::Margins;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_markers::{LatchProbeAction, Paint, ProbeState};
use rpar_robot::{Robot, SetJoints, VolumeCheck};
use rpar_schedule::testing::headless;
use rpar_schedule::{WorkflowFacts, WorkflowPlugin};

fn app() -> App {
    let mut app = headless();
    rpar_robot::add_builtin_robot(&mut app, "puma560").expect("built-in");
    app.add_plugins((WorkflowPlugin, CfvPlugin));
    app.update();
    app
}

fn tip_at(app: &mut App, p: Vector3<f64>) {
    let mut probe = app.world_mut().resource_mut::<ProbeState>();
    probe.base_t_probe = Some(rpar_core::pose::Pose::translation(p.x, p.y, p.z));
    probe.tip = Some(p);
    probe.status = rpar_core::tracking::MarkerStatus::Seen;
}

#[test]
fn painting_puts_eq_3_spheres_on_the_samples_and_tells_the_workflow() {
    let mut app = app();
    let brush = Brush {
        radius: 0.05,
        margins: Margins {
            robot: 0.002,
            tracking: 0.004,
            modelling: 0.006,
        },
        erase_radius: 0.02,
    };
    app.world_mut().write_message(CfvCommand::SetBrush(brush));
    app.world_mut()
        .write_message(LatchProbeAction::<Paint>::new(true));
    let samples = [
        Vector3::new(0.4, 0.0, 0.3),
        Vector3::new(0.4, 0.0, 0.3), // the probe held still: covered, skipped
        Vector3::new(0.5, 0.1, 0.3),
    ];
    for p in samples {
        tip_at(&mut app, p);
        app.update();
    }
    app.world_mut()
        .write_message(LatchProbeAction::<Paint>::new(false));
    app.update();
    app.update();
    let cfv = &app.world().resource::<CfvVolume>().0;
    let r0 = 0.05 - 0.012;
    let got: Vec<(Vector3<f64>, f64)> =
        cfv.spheres().iter().map(|s| (s.center, s.radius)).collect();
    assert_eq!(got.len(), 2, "{got:?}");
    for ((c, r), want) in got.iter().zip([samples[0], samples[2]]) {
        assert_eq!(*c, want, "a sphere sits on a sample, never between");
        assert!((r - r0).abs() < 1e-12);
    }
    assert_eq!(*app.world().resource::<Brush>(), brush);
    assert_eq!(app.world().resource::<WorkflowFacts>().spheres, 2);
}

#[test]
fn the_robot_gets_the_validators_verdict_whenever_volume_or_joints_change() {
    let (robot, a, _, tube) = rpar_core::scenario::reference_task().expect("task");
    let mut app = app();
    let e = {
        let w = app.world_mut();
        w.query_filtered::<Entity, With<Robot>>()
            .single(w)
            .expect("robot")
    };
    app.world_mut().write_message(SetJoints(a));
    app.world_mut().write_message(CfvCommand::Restore {
        cfv: Box::new(tube.clone()),
        brush: Brush::default(),
    });
    for _ in 0..3 {
        app.update();
    }
    let v = Validator::new(&robot, &tube, &[], CheckSettings::default());
    assert_eq!(v.check(&a), Ok(()), "the task's start is inside its tube");
    assert_eq!(
        app.world().get::<VolumeCheck>(e),
        Some(&VolumeCheck(Some(Ok(()))))
    );
    let outside = rpar_core::Joints::from([2.5, 0.0, -1.0, 0.0, 0.5, 0.0]);
    app.world_mut().write_message(SetJoints(outside));
    for _ in 0..3 {
        app.update();
    }
    let want = v.check(&outside);
    assert!(want.is_err());
    assert_eq!(
        app.world().get::<VolumeCheck>(e),
        Some(&VolumeCheck(Some(want)))
    );
    // An empty volume checks nothing.
    app.world_mut().write_message(CfvCommand::Clear);
    for _ in 0..3 {
        app.update();
    }
    assert_eq!(app.world().get::<VolumeCheck>(e), Some(&VolumeCheck(None)));
    assert_eq!(app.world().resource::<WorkflowFacts>().spheres, 0);
}
