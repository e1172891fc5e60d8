//! The core's registration against OpenCV's `calibrateRobotWorldHandEye` (Shah and Li) on the
//! same pairs: exact pairs give all three the truth, and on clean noisy pairs the core's robust
//! refinement lands within the noise of OpenCV's closed forms.

use rpar_core::pose::{distance, from_xyz_rpy};
use rpar_core::register::{RegisterSettings, register_pairs, synthetic_pairs};
use rpar_tracking::handeye::{Method, robot_world_hand_eye};

#[test]
fn the_registration_agrees_with_opencvs_robot_world_hand_eye() {
    let mount = from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 3f64.to_radians()]);
    let marker = from_xyz_rpy([0.02, -0.01, 0.06], [0.2, -0.1, 1.5]);
    for (mm, deg, tol_mm, tol_deg) in [(0.0, 0.0, 1e-3, 1e-4), (0.5, 0.1, 1.5, 0.15)] {
        let pairs = synthetic_pairs(&mount, &marker, 15, mm, deg, 21);
        let ours = register_pairs(&pairs, &RegisterSettings::default()).expect("solves");
        assert!(ours.outliers.is_empty(), "clean pairs: {:?}", ours.outliers);
        for method in [Method::Shah, Method::Li] {
            let (x, y) = robot_world_hand_eye(&pairs, method).expect("OpenCV solves");
            let (dp, da) = distance(&x.inverse(), &ours.mount);
            assert!(
                dp * 1e3 < tol_mm && da.to_degrees() < tol_deg,
                "{method:?} at {mm} mm noise: the mounts differ by {:.4} mm, {:.4}°",
                dp * 1e3,
                da.to_degrees()
            );
            let (dp, da) = distance(&y, &ours.marker_in_flange);
            assert!(
                dp * 1e3 < tol_mm && da.to_degrees() < tol_deg,
                "{method:?}: Y"
            );
            // And both near the truth.
            let (dp, _) = distance(&x.inverse(), &mount);
            assert!(dp * 1e3 < 2.0, "{method:?}: {dp}");
        }
    }
}
