//! The mouse probe's geometry against the pinhole model: a drag of (du, dv) pixels moves the
//! tip's projection by exactly (du, dv) at unchanged depth, the wheel moves it along its view
//! ray (same pixel), and turning keys rotate the probe about its tip (the tip stays put).

use nalgebra::{Point3, Vector3};
use rpar_camera::Intrinsics;
use rpar_core::pose;
use rpar_markers::mouse::{ProbeInput, apply_input};

fn setup() -> (Intrinsics, rpar_core::pose::Pose) {
    let k = Intrinsics {
        fx: 600.0,
        fy: 580.0,
        cx: 322.0,
        cy: 241.0,
        width: 640,
        height: 480,
    };
    let base_t_camera = pose::looking_at(
        &Vector3::new(0.95, -0.62, 1.05),
        &Vector3::new(0.18, 0.0, 0.22),
    )
    .expect("camera");
    (k, base_t_camera.inverse())
}

fn pixel(k: &Intrinsics, c_t_b: &rpar_core::pose::Pose, p: &Point3<f64>) -> ([f64; 2], f64) {
    let c = c_t_b * p;
    (k.project_cv([c.x, c.y, c.z]).expect("in front"), c.z)
}

#[test]
fn drags_move_the_tip_by_the_dragged_pixels() {
    let (k, c_t_b) = setup();
    let tip = Vector3::new(0.0, 0.0, -0.10);
    let probe = pose::from_xyz_rpy([0.3, 0.05, 0.4], [0.2, -0.1, 0.7]);
    let tip_of = |p: &rpar_core::pose::Pose| p * Point3::from(tip);
    let (px0, z0) = pixel(&k, &c_t_b, &tip_of(&probe));
    let moved = apply_input(
        &probe,
        &tip,
        &c_t_b,
        &k,
        &ProbeInput {
            drag_px: [37.0, -12.5],
            ..Default::default()
        },
    );
    let (px1, z1) = pixel(&k, &c_t_b, &tip_of(&moved));
    assert!(
        (px1[0] - px0[0] - 37.0).abs() < 1e-9 && (px1[1] - px0[1] + 12.5).abs() < 1e-9,
        "{px0:?} → {px1:?}"
    );
    assert!((z1 - z0).abs() < 1e-12);
    assert!(moved.rotation.angle_to(&probe.rotation) < 1e-12);

    let deeper = apply_input(
        &probe,
        &tip,
        &c_t_b,
        &k,
        &ProbeInput {
            depth: 0.05,
            ..Default::default()
        },
    );
    let (px2, _) = pixel(&k, &c_t_b, &tip_of(&deeper));
    assert!((px2[0] - px0[0]).abs() < 1e-9 && (px2[1] - px0[1]).abs() < 1e-9);
    let d = (tip_of(&deeper) - tip_of(&probe)).norm();
    assert!((d - 0.05).abs() < 1e-12);

    let turned = apply_input(
        &probe,
        &tip,
        &c_t_b,
        &k,
        &ProbeInput {
            roll: 0.3,
            tilt: -0.2,
            turn: 0.5,
            ..Default::default()
        },
    );
    assert!((tip_of(&turned) - tip_of(&probe)).norm() < 1e-12);
    assert!(turned.rotation.angle_to(&probe.rotation) > 0.3);
}

/// The mouse probe in a headless app at 2 frames a second: the cursor wanders over a panel,
/// then the button goes down in the view and the cursor moves. Nothing moves at the press, and
/// after it the tip's pixel moves with the cursor, scaled by the view's own rectangle, so the
/// tip stays under the cursor.
#[test]
fn a_drag_starts_where_the_button_went_down_and_keeps_the_tip_under_the_cursor() {
    use bevy::prelude::*;
    use bevy::window::PrimaryWindow;
    use rpar_camera::{CameraFeedPlugin, CameraStatus, ViewArea};
    use rpar_markers::{MarkersPlugin, MouseProbe, TrackingConfig, WorldState};
    use rpar_schedule::Step;

    let (k, c_t_b) = setup();
    let tip = [0.0, 0.0, -0.10];
    let map = rpar_core::tracking::MarkerMap {
        dictionary: "DICT_4X4_50".into(),
        boards: Vec::new(),
        markers: vec![
            rpar_core::tracking::MarkerSpec {
                id: 0,
                role: rpar_core::tracking::MarkerRole::Base,
                size: 0.08,
                tip: None,
                pivot_rms: None,
            },
            rpar_core::tracking::MarkerSpec {
                id: 1,
                role: rpar_core::tracking::MarkerRole::Probe,
                size: 0.05,
                tip: Some(tip),
                pivot_rms: None,
            },
        ],
    };
    let home = pose::from_xyz_rpy([0.3, 0.05, 0.4], [0.0, 0.0, 0.3]);
    let mut app = rpar_schedule::testing::headless();
    app.insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(
        std::time::Duration::from_millis(500),
    ))
    .init_state::<Step>()
    .init_resource::<ButtonInput<MouseButton>>()
    .insert_resource(TrackingConfig {
        map,
        settings: rpar_core::tracking::TrackSettings::default(),
    })
    .add_plugins((CameraFeedPlugin, MarkersPlugin));
    app.insert_resource(k);
    app.world_mut()
        .resource_mut::<CameraStatus>()
        .synthetic_probe = Some(home);
    app.world_mut().resource_mut::<WorldState>().camera_t_base = Some(c_t_b);
    let window = app
        .world_mut()
        .spawn((Window::default(), PrimaryWindow))
        .id();
    // The panels leave 960×720 logical px at x = 250 for the view: the 640×480 image is fitted
    // at 1.5×, 960 px wide.
    app.world_mut().write_message(ViewArea {
        rect: Rect::new(250.0, 0.0, 1210.0, 720.0),
        scale_factor: 1.0,
    });
    let cursor = |app: &mut App, at: Vec2| {
        app.world_mut()
            .get_mut::<Window>(window)
            .expect("window")
            .set_cursor_position(Some(at));
    };
    let press = |app: &mut App, down: bool| {
        let mut b = app.world_mut().resource_mut::<ButtonInput<MouseButton>>();
        b.clear();
        if down {
            b.press(MouseButton::Left);
        } else {
            b.release(MouseButton::Left);
        }
    };
    let commanded = |app: &App| app.world().resource::<MouseProbe>().base_t_probe;
    let tip_px = |p: &rpar_core::pose::Pose| {
        let t = p * Point3::from(Vector3::from(tip));
        pixel(&k, &c_t_b, &t).0
    };
    cursor(&mut app, Vec2::new(100.0, 300.0)); // over the left panel
    app.update();
    app.update();
    assert_eq!(commanded(&app), home);
    // Half a second later the button goes down in the view, far from where the cursor was.
    cursor(&mut app, Vec2::new(700.0, 400.0));
    press(&mut app, true);
    app.update();
    assert_eq!(commanded(&app), home, "no jump at the press");
    // The drag: 60 logical px right and 30 up, at 1.5 logical px per image px.
    cursor(&mut app, Vec2::new(760.0, 370.0));
    app.world_mut()
        .resource_mut::<ButtonInput<MouseButton>>()
        .clear_just_pressed(MouseButton::Left);
    app.update();
    let (before, after) = (tip_px(&home), tip_px(&commanded(&app)));
    let moved = [after[0] - before[0], after[1] - before[1]];
    assert!(
        (moved[0] - 40.0).abs() < 1e-6 && (moved[1] + 20.0).abs() < 1e-6,
        "the tip moved {moved:?} image px, the cursor 40, −20"
    );
    // Released: further motion does nothing.
    press(&mut app, false);
    cursor(&mut app, Vec2::new(900.0, 100.0));
    let held = commanded(&app);
    app.update();
    assert_eq!(commanded(&app), held);
}
