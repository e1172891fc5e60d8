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
