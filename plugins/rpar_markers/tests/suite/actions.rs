//! The probe actions headless: a key counts only in its action's step and while no panel has
//! the keyboard, a panel's latch holds the action on anywhere, and leaving the step turns it
//! off and clears the latch; the tracker turns detections into the probe tip by eq. (1).

use bevy::prelude::*;
use rpar_camera::{MarkerObservations, Observation};
use rpar_core::pose;
use rpar_core::tracking::{MarkerMap, MarkerRole, MarkerSpec, TrackSettings};
use rpar_markers::{
    Erase, LatchProbeAction, MarkersPlugin, Paint, PanelCapture, PointerCaptured, ProbeAction,
    ProbeState, Record, TrackingConfig, WorldState,
};
use rpar_schedule::Step;
use rpar_schedule::testing::headless;

fn app() -> App {
    let mut app = headless();
    app.init_state::<Step>()
        .init_resource::<ButtonInput<KeyCode>>()
        .add_plugins(MarkersPlugin);
    app.update();
    app
}

fn active<A: rpar_markers::ProbeActionKind>(app: &App) -> (bool, bool) {
    let a = app.world().resource::<ProbeAction<A>>();
    (a.active, a.latched)
}

fn press(app: &mut App, key: KeyCode, down: bool) {
    let mut keys = app.world_mut().resource_mut::<ButtonInput<KeyCode>>();
    if down {
        keys.press(key);
    } else {
        keys.release(key);
    }
}

fn step(app: &mut App, s: Step) {
    app.world_mut().resource_mut::<NextState<Step>>().set(s);
    app.update();
}

#[test]
fn keys_count_in_their_step_latches_anywhere_and_leaving_the_step_stops_both() {
    let mut app = app();
    press(&mut app, KeyCode::Space, true);
    app.update();
    assert_eq!(
        active::<Paint>(&app),
        (false, false),
        "Space outside the paint step"
    );
    step(&mut app, Step::PaintCfv);
    app.update();
    assert_eq!(active::<Paint>(&app), (true, false));
    assert_eq!(
        active::<Record>(&app),
        (false, false),
        "Space records only when demonstrating"
    );
    assert_eq!(active::<Erase>(&app), (false, false));
    // A panel with the keyboard takes the key.
    app.world_mut().write_message(PanelCapture(PointerCaptured {
        pointer: false,
        keyboard: true,
    }));
    app.update();
    app.update();
    assert_eq!(active::<Paint>(&app), (false, false));
    // The panel's latch holds erasing on without a key.
    app.world_mut()
        .write_message(LatchProbeAction::<Erase>::new(true));
    app.update();
    assert_eq!(active::<Erase>(&app), (true, true));
    step(&mut app, Step::SelectConfigurations);
    assert_eq!(
        active::<Erase>(&app),
        (false, false),
        "leaving the step stops it"
    );
    // Latched in another step, it is on there too.
    press(&mut app, KeyCode::Space, false);
    app.world_mut()
        .write_message(LatchProbeAction::<Record>::new(true));
    app.update();
    assert_eq!(active::<Record>(&app), (true, true));
    app.world_mut()
        .write_message(LatchProbeAction::<Record>::new(false));
    app.update();
    assert_eq!(active::<Record>(&app), (false, false));
}

#[test]
fn detections_become_the_probe_tip_in_the_base_frame() {
    let tip = [0.0, 0.0, -0.12];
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
                size: 0.04,
                tip: Some(tip),
                pivot_rms: None,
            },
        ],
    };
    let mut app = headless();
    app.init_state::<Step>()
        .insert_resource(TrackingConfig {
            map,
            settings: TrackSettings::default(),
        })
        .add_plugins(MarkersPlugin);
    app.update();
    let camera_t_base = pose::from_xyz_rpy([0.1, -0.2, 1.4], [2.5, 0.1, -0.3]);
    let base_t_probe = pose::from_xyz_rpy([0.35, 0.05, 0.3], [0.4, -0.2, 1.1]);
    for i in 0..5 {
        let obs = |id: u32, p: pose::Pose| Observation {
            id,
            corners: [[0.0; 2]; 4],
            camera_t_marker: p,
            reproj_px: 0.1,
            members: None,
            used: Vec::new(),
        };
        app.world_mut().write_message(MarkerObservations {
            time: f64::from(i) / 30.0,
            frame: i as u64,
            observations: vec![obs(0, camera_t_base), obs(1, camera_t_base * base_t_probe)],
        });
        app.update();
    }
    let probe = *app.world().resource::<ProbeState>();
    let world = *app.world().resource::<WorldState>();
    assert!(probe.live() && !world.base_frozen);
    let expected = base_t_probe * nalgebra::Point3::from(tip);
    let got = probe.tip.expect("tip");
    assert!((got - expected.coords).norm() < 1e-9, "{got} vs {expected}");
}
