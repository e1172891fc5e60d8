//! Registration of the real robot to base B: `A_i·Y = X·B_i` from synthetic pairs with known
//! answers, noise and a corrupted pair; touched points; and the inputs that cannot determine the
//! answer.

use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rpar_core::Pose;
use rpar_core::pose::{distance, from_xyz_rpy};
use rpar_core::register::{
    Pair, RegisterError, RegisterSettings, closed_form, register_pairs, register_points,
    synthetic_pairs,
};
use rpar_core::rng::SplitMix64;

/// The mount of the test: 30 mm, −20 mm, 5 mm and 3° of yaw off B.
fn true_mount() -> Pose {
    from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 3f64.to_radians()])
}

fn true_marker() -> Pose {
    from_xyz_rpy(
        [0.02, -0.01, 0.06],
        [10f64.to_radians(), -5f64.to_radians(), 90f64.to_radians()],
    )
}

fn pairs(n: usize, mm: f64, deg: f64, seed: u64) -> Vec<Pair> {
    synthetic_pairs(&true_mount(), &true_marker(), n, mm, deg, seed)
}

fn assert_close(what: &str, got: &Pose, want: &Pose, mm: f64, deg: f64) {
    let (dp, da) = distance(got, want);
    assert!(
        dp * 1e3 <= mm && da.to_degrees() <= deg,
        "{what}: off by {:.3} mm and {:.3}°",
        dp * 1e3,
        da.to_degrees()
    );
}

#[test]
fn exact_pairs_give_the_answer_in_closed_form() {
    let p = pairs(8, 0.0, 0.0, 1);
    let (x, y) = closed_form(&p);
    assert_close("X", &x, &true_mount().inverse(), 1e-6, 1e-6);
    assert_close("Y", &y, &true_marker(), 1e-6, 1e-6);
    let reg = register_pairs(&p, &RegisterSettings::default()).expect("solves");
    assert!(reg.rms_mm < 1e-6 && reg.rms_deg < 1e-6, "{reg:?}");
    assert!(reg.outliers.is_empty());
}

/// The test: 0.5 mm and 0.1° of noise per axis, one pair corrupted by 25 mm and 4°.
#[test]
fn noisy_pairs_with_one_corrupted_recover_both_transforms_and_name_it() {
    for seed in 1..=5 {
        let mut p = pairs(15, 0.5, 0.1, seed);
        let bad = 6;
        p[bad].observed =
            from_xyz_rpy([0.025, 0.0, 0.0], [0.0, 4f64.to_radians(), 0.0]) * p[bad].observed;
        let reg = register_pairs(&p, &RegisterSettings::default()).expect("solves");
        assert_close("mount", &reg.mount, &true_mount(), 2.0, 0.2);
        assert_close(
            "marker in flange",
            &reg.marker_in_flange,
            &true_marker(),
            2.0,
            0.2,
        );
        assert_eq!(reg.outliers, vec![bad], "seed {seed}: {:?}", reg.per_pair);
        assert!(reg.per_pair[bad].mm > 10.0);
        // The noise is 0.87 mm and 0.17° in 3-D; the inliers' RMS says so.
        assert!((0.4..1.5).contains(&reg.rms_mm), "rms {} mm", reg.rms_mm);
        assert!((0.08..0.3).contains(&reg.rms_deg), "rms {}°", reg.rms_deg);
        // The 1σ bound is of the size of the error actually made.
        let (dp, da) = distance(&reg.mount, &true_mount());
        assert!(
            reg.sigma_mm > 0.0 && dp * 1e3 < 4.0 * reg.sigma_mm,
            "{dp} vs {}",
            reg.sigma_mm
        );
        assert!(
            da.to_degrees() < 4.0 * reg.sigma_deg,
            "{da} vs {}",
            reg.sigma_deg
        );
        assert!(reg.sigma_mm < 2.0 && reg.sigma_deg < 0.2, "{reg:?}");
    }
}

#[test]
fn rotations_about_one_axis_or_too_few_poses_are_refused() {
    let (m, y) = (true_mount(), true_marker());
    let one_axis: Vec<Pair> = (0..10)
        .map(|i| {
            let a = Pose::from_parts(
                Translation3::new(0.4 + 0.02 * f64::from(i), 0.1, 0.3),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 * f64::from(i)),
            );
            Pair {
                robot: a,
                observed: m * a * y,
            }
        })
        .collect();
    match register_pairs(&one_axis, &RegisterSettings::default()) {
        Err(RegisterError::OneAxis { spread_deg, .. }) => assert!(spread_deg < 1.0),
        other => panic!("expected OneAxis, got {other:?}"),
    }
    let msg = register_pairs(&one_axis, &RegisterSettings::default())
        .expect_err("one axis")
        .to_string();
    assert!(msg.contains("two independent axes"), "{msg}");
    assert!(matches!(
        register_pairs(&pairs(2, 0.0, 0.0, 3), &RegisterSettings::default()),
        Err(RegisterError::TooFew {
            needed: 3,
            found: 2,
            ..
        })
    ));
}

fn touch_points(mount: &Pose, noise_mm: f64, seed: u64) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let mut rng = SplitMix64::new(seed);
    let robot: Vec<Vector3<f64>> = (0..6)
        .map(|_| {
            Vector3::new(
                rng.range(0.3, 0.7),
                rng.range(-0.3, 0.3),
                rng.range(0.0, 0.2),
            )
        })
        .collect();
    let probe = robot
        .iter()
        .map(|p| {
            mount * nalgebra::Point3::from(*p)
                + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise_mm * 1e-3
        })
        .map(|p| p.coords)
        .collect();
    (robot, probe)
}

#[test]
fn touched_points_give_the_mount_with_each_residual() {
    let (robot, probe) = touch_points(&true_mount(), 0.3, 9);
    let reg = register_points(&robot, &probe, &RegisterSettings::default()).expect("fits");
    // The base's origin is 0.3–0.7 m from the points, so a tenth of a degree moves it a
    // millimetre; σ says so.
    assert_close("mount", &reg.mount, &true_mount(), 2.0, 0.2);
    assert_eq!(reg.per_pair.len(), 6);
    assert!(
        reg.rms_mm < 0.6 && reg.per_pair.iter().all(|r| r.mm < 1.5),
        "{reg:?}"
    );
    let (dp, da) = distance(&reg.mount, &true_mount());
    assert!(
        dp * 1e3 < 4.0 * reg.sigma_mm && da.to_degrees() < 4.0 * reg.sigma_deg,
        "{reg:?}"
    );
    // Exact points: the mount itself.
    let (robot, probe) = touch_points(&true_mount(), 0.0, 10);
    let reg = register_points(&robot, &probe, &RegisterSettings::default()).expect("fits");
    assert_close("mount", &reg.mount, &true_mount(), 1e-6, 1e-6);
}

#[test]
fn touch_points_that_cannot_fix_the_mount_are_refused() {
    let s = RegisterSettings::default();
    let line: Vec<Vector3<f64>> = (0..5)
        .map(|i| Vector3::new(0.3 + 0.1 * f64::from(i), 0.1, 0.0))
        .collect();
    let on = |pts: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
        pts.iter()
            .map(|p| (true_mount() * nalgebra::Point3::from(*p)).coords)
            .collect()
    };
    assert!(matches!(
        register_points(&line, &on(&line), &s),
        Err(RegisterError::Degenerate {
            shape: "collinear",
            ..
        })
    ));
    let same = vec![Vector3::new(0.4, 0.1, 0.0); 4];
    assert!(matches!(
        register_points(&same, &on(&same), &s),
        Err(RegisterError::Degenerate {
            shape: "coincident",
            ..
        })
    ));
    assert!(matches!(
        register_points(&line[..2], &on(&line[..2]), &s),
        Err(RegisterError::TooFew { found: 2, .. })
    ));
    // Scaled by 10 %: no rigid transform fits.
    let (robot, probe) = touch_points(&true_mount(), 0.0, 11);
    let scaled: Vec<Vector3<f64>> = probe.iter().map(|p| p * 1.1).collect();
    let err = register_points(&robot, &scaled, &s).expect_err("not rigid");
    assert!(matches!(err, RegisterError::Residual { .. }), "{err}");
    assert!(err.to_string().contains("mm RMS"), "{err}");
}
