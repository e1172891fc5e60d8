//! "Measure tracking error" headless: Start collects three seconds of frames and gives `b` as
//! the sum of its parts (the map's pivot residual among them), a still probe's spread is nil; a probe that moves is refused; Cancel drops the measurement.

use bevy::prelude::*;
use rpar_camera::{Intrinsics, MarkerObservations, Observation};
use rpar_core::pose;
use rpar_core::tracking::{MarginError, MarkerMap, MarkerRole, MarkerSpec, TrackSettings};
use rpar_markers::{MarkersPlugin, MeasureTrackingError, TrackingConfig, TrackingErrorMeasurement};
use rpar_schedule::Step;
use rpar_schedule::testing::headless;

fn app() -> App {
    let map = MarkerMap {
        dictionary: "DICT_4X4_50".into(),
        boards: Vec::new(),
        markers: vec![
            MarkerSpec {
                id: 0,
                role: MarkerRole::Base,
                size: 0.08,
                tip: None,
                pivot_rms: None,
            },
            MarkerSpec {
                id: 1,
                role: MarkerRole::Probe,
                size: 0.05,
                tip: Some([0.0, 0.0, -0.1]),
                // The tip from `rpar pivot`, whose residual the margin adds.
                pivot_rms: Some(0.0015),
            },
        ],
    };
    let mut app = headless();
    app.init_state::<Step>()
        .insert_resource(TrackingConfig {
            map,
            settings: TrackSettings::default(),
        })
        .insert_resource(Intrinsics {
            fx: 600.0,
            fy: 600.0,
            cx: 320.0,
            cy: 240.0,
            width: 640,
            height: 480,
        })
        .add_plugins(MarkersPlugin);
    app.update();
    app
}

/// Frames at 30 fps from `t0` for `seconds`, the probe at `base_t_probe(t)`.
fn feed(app: &mut App, t0: f64, seconds: f64, base_t_probe: impl Fn(f64) -> pose::Pose) {
    let camera_t_base = pose::from_xyz_rpy([0.1, -0.2, 1.2], [2.5, 0.1, -0.3]);
    let obs = |id: u32, p: pose::Pose| Observation {
        id,
        corners: [[0.0; 2]; 4],
        camera_t_marker: p,
        reproj_px: 0.1,
        members: None,
        used: Vec::new(),
    };
    for i in 0..(seconds * 30.0) as u64 {
        let t = t0 + i as f64 / 30.0;
        app.world_mut().write_message(MarkerObservations {
            time: t,
            frame: i,
            observations: vec![
                obs(0, camera_t_base),
                obs(1, camera_t_base * base_t_probe(t)),
            ],
        });
        app.update();
    }
}

#[test]
fn a_still_probe_gives_the_sum_of_its_parts_and_a_moving_one_is_refused() {
    let mut app = app();
    let still = |_| pose::from_xyz_rpy([0.35, 0.05, 0.3], [0.0, 0.0, 0.4]);
    feed(&mut app, 0.0, 0.5, still);
    app.world_mut().write_message(MeasureTrackingError::Start);
    feed(&mut app, 0.5, 3.2, still);
    let m = app.world().resource::<TrackingErrorMeasurement>().clone();
    assert!(m.progress().is_none(), "the stretch is over");
    let r = m.result.expect("a result").expect("a margin");
    assert!((85..=92).contains(&r.frames), "{} frames", r.frames);
    assert!(r.tip_3sigma < 1e-9 && r.base_jitter_3sigma < 1e-9, "{r:?}");
    assert!(r.fit_p99 > 1e-3 && r.fit_p99 < 0.05, "{r:?}");
    assert_eq!(r.pivot_residual, 0.0015);
    let sum = r.tip_3sigma + r.base_jitter_3sigma + r.fit_p99 + r.pivot_residual;
    assert!((r.b - sum).abs() < 1e-12);

    // A probe swept 10 cm while it should be still.
    app.world_mut().write_message(MeasureTrackingError::Start);
    feed(&mut app, 4.0, 3.2, |t| {
        pose::from_xyz_rpy([0.35 + 0.03 * (t - 4.0), 0.05, 0.3], [0.0, 0.0, 0.4])
    });
    let m = app.world().resource::<TrackingErrorMeasurement>().clone();
    assert!(
        matches!(m.result, Some(Err(MarginError::Moved { .. }))),
        "{:?}",
        m.result
    );

    // Cancelled halfway: no result, not measuring.
    app.world_mut().write_message(MeasureTrackingError::Start);
    feed(&mut app, 8.0, 1.0, still);
    assert!(
        app.world()
            .resource::<TrackingErrorMeasurement>()
            .progress()
            .is_some()
    );
    app.world_mut().write_message(MeasureTrackingError::Cancel);
    feed(&mut app, 9.0, 3.0, still);
    let m = app.world().resource::<TrackingErrorMeasurement>();
    assert!(m.progress().is_none() && m.result.is_none());
}
