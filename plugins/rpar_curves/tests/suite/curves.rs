//! The curves plugin headless: restored demonstrations become the plugin's, learning them runs
//! as a job whose curve lies on the known seam they were traced from (below the tracing
//! noise), and its geometry is resampled for drawing; settings sent by a panel are the
//! plugin's.

use bevy::prelude::*;
use nalgebra::Vector3;
use rpar_core::curve::synth::{DemoNoise, KnownCurve, Shape, demonstrate, metrics};
use rpar_core::rng::SplitMix64;
use rpar_curves::{
    CurrentCurve, CurveGeometry, CurveSettings, CurvesPlugin, Demonstrations, LearnedPath,
    RestoreCurves, SetCurveSettings,
};
use rpar_schedule::testing::{headless, run_until};
use rpar_schedule::{WorkflowFacts, WorkflowPlugin};

fn app() -> App {
    let mut app = headless();
    rpar_robot::add_builtin_robot(&mut app, "kr6r900").expect("built-in");
    app.add_plugins((WorkflowPlugin, rpar_cfv::CfvPlugin, CurvesPlugin));
    app.update();
    app
}

#[test]
fn restored_demonstrations_learn_the_seam_they_were_traced_from() {
    let seam = KnownCurve::new(Shape::BentSheet, Vector3::new(0.5, -0.3, 0.2));
    let sigma = 0.003;
    let noise = DemoNoise {
        sigma,
        ..Default::default()
    };
    let mut rng = SplitMix64::new(11);
    let demos: Vec<_> = (1..=3)
        .map(|i| demonstrate(&seam, i, &noise, &mut rng))
        .collect();
    let mut app = app();
    let settings = CurveSettings {
        spacing: 0.004,
        ..CurveSettings::default()
    };
    app.world_mut().write_message(RestoreCurves {
        demos: demos.clone(),
        polyline: vec![],
        settings: settings.clone(),
        orientation: None,
        learn: true,
        follow: false,
    });
    app.update();
    let d = app.world().resource::<Demonstrations>();
    assert_eq!(d.demos.len(), 3);
    assert_eq!(d.demos[1].points, demos[1].points);
    assert_eq!(*app.world().resource::<CurveSettings>(), settings);
    let e = app
        .world()
        .resource::<CurrentCurve>()
        .entity
        .expect("curve");
    assert!(
        run_until(&mut app, 60_000, |a| a
            .world()
            .get::<CurveGeometry>(e)
            .is_some()),
        "learning finished"
    );
    let learned = app.world().get::<LearnedPath>(e).expect("learned");
    let pts: Vec<Vector3<f64>> = learned.curve.sample(500).iter().map(|s| s.p).collect();
    let m = metrics(&pts, &seam);
    assert!(m.rms < sigma, "RMS {} m against σ = {sigma} m", m.rms);
    let g = app.world().get::<CurveGeometry>(e).expect("geometry");
    let steps: Vec<f64> = g.points.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    let (last, even) = steps.split_last().expect("points");
    for step in even {
        assert!(
            (step - 0.004).abs() < 0.001,
            "resampled every 4 mm, {step} m here"
        );
    }
    assert!(*last <= 0.005, "the remainder at the end, {last} m");
    app.update();
    let f = app.world().resource::<WorkflowFacts>();
    assert!(f.learned && f.demos == 3);
    // A panel's settings become the plugin's.
    let mut edited = settings.clone();
    edited.follow.speed = 0.02;
    app.world_mut()
        .write_message(SetCurveSettings(edited.clone()));
    app.update();
    assert_eq!(*app.world().resource::<CurveSettings>(), edited);
}
