//! Forward kinematics, Jacobian and inverse kinematics against independent truth: a separate
//! textbook DH implementation fed the Robotics Toolbox's PUMA 560 table, hand-derived poses,
//! finite differences of FK, and FK→IK→FK round trips over every branch.

use crate::common;

use std::collections::HashSet;
use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix4, Vector3};
use rpar_core::ik::{Elbow, Shoulder, Wrist};
use rpar_core::rng::SplitMix64;
use rpar_core::{IkError, Joints, RobotModel, pose};

use common::{random_q, robots, wrap};

/// The Robotics Toolbox's PUMA 560 table (models/DH/Puma560.py): d, a, alpha per joint.
const RTB_PUMA: [(f64, f64, f64); 6] = [
    (26.45 * 0.0254, 0.0, FRAC_PI_2),
    (0.0, 0.4318, 0.0),
    (0.15005, 0.0203, -FRAC_PI_2),
    (0.4318, 0.0, FRAC_PI_2),
    (0.0, 0.0, -FRAC_PI_2),
    (0.0, 0.0, 0.0),
];

/// The standard DH matrix written out element by element, as `DHRobot.fkine` multiplies it.
fn textbook_fk(q: &Joints) -> Matrix4<f64> {
    let mut t = Matrix4::identity();
    for (i, &(d, a, al)) in RTB_PUMA.iter().enumerate() {
        let (st, ct) = q[i].sin_cos();
        let (sa, ca) = al.sin_cos();
        #[rustfmt::skip]
        let m = Matrix4::new(
            ct, -st * ca,  st * sa, a * ct,
            st,  ct * ca, -ct * sa, a * st,
            0.0,      sa,       ca,      d,
            0.0,     0.0,      0.0,    1.0,
        );
        t *= m;
    }
    t
}

fn puma() -> RobotModel {
    RobotModel::load("puma560").expect("puma560 loads")
}

#[test]
fn puma_fk_matches_the_toolbox_table_everywhere() {
    let r = puma();
    let mut rng = SplitMix64::new(1);
    for _ in 0..2000 {
        // Any configuration, not only inside the limits.
        let q = Joints::from_fn(6, |_| rng.range(-PI, PI));
        let ours = r.fk(&q).to_homogeneous();
        let truth = textbook_fk(&q);
        assert!((ours - truth).abs().max() < 1e-12, "q = {q:?}");
    }
}

#[test]
fn puma_fk_matches_hand_derived_poses() {
    let r = puma();
    // qz: upper arm along x, forearm up (L shape). The wrist centre is a2 + a3 forward, d3 to
    // the right (−y), and d1 + d4 up; every frame is aligned with the base.
    let t = r.fk(&Joints::zeros(6));
    let p = t.translation.vector;
    assert!((p - Vector3::new(0.4318 + 0.0203, -0.15005, 0.67183 + 0.4318)).norm() < 1e-12);
    assert!(t.rotation.angle() < 1e-12);
    // qr (READY): upper arm up, forearm up: a3 forward, −d3 sideways, d1 + a2 + d4 up.
    let t = r.fk(&Joints::from([0.0, FRAC_PI_2, -FRAC_PI_2, 0.0, 0.0, 0.0]));
    let p = t.translation.vector;
    assert!((p - Vector3::new(0.0203, -0.15005, 0.67183 + 0.4318 + 0.4318)).norm() < 1e-12);
    // qs: stretched along x: a2 + d4 forward, a3 down.
    let p = r
        .fk(&Joints::from([0.0, 0.0, -FRAC_PI_2, 0.0, 0.0, 0.0]))
        .translation
        .vector;
    assert!((p - Vector3::new(0.4318 + 0.4318, -0.15005, 0.67183 - 0.0203)).norm() < 1e-12);
}

#[test]
fn irb120_and_kr6_zero_pose_match_the_makers_drawings() {
    // ABB: flange at 374 mm forward and 630 mm up, pointing along +x, tool0 x axis down.
    let r = RobotModel::load("irb120").expect("irb120");
    let t = r.fk(&Joints::zeros(6));
    assert!((t.translation.vector - Vector3::new(0.374, 0.0, 0.630)).norm() < 1e-12);
    assert!((pose::z_axis(&t) - Vector3::x()).norm() < 1e-12);
    assert!((t.rotation * Vector3::x() - -Vector3::z()).norm() < 1e-12);
    // KUKA: mechanical zero, flange at 25 + 420 + 80 mm forward and 400 + 455 + 35 mm up.
    let r = RobotModel::load("kr6r900").expect("kr6r900");
    let t = r.fk(&Joints::zeros(6));
    assert!((t.translation.vector - Vector3::new(0.525, 0.0, 0.890)).norm() < 1e-12);
    assert!((pose::z_axis(&t) - Vector3::x()).norm() < 1e-12);
}

#[test]
fn fk_frames_agree_with_fk_and_mount() {
    for mut r in robots() {
        r.mount = pose::from_xyz_rpy([0.3, -0.2, 0.1], [0.1, -0.2, 0.7]);
        let mut rng = SplitMix64::new(7);
        for _ in 0..100 {
            let q = random_q(&r, &mut rng);
            let f = r.fk_frames(&q);
            let (dp, da) = pose::distance(&f.tool, &r.fk(&q));
            assert!(dp < 1e-12 && da < 1e-12);
            let (dp, da) = pose::distance(&f.links[0], &r.mount);
            assert!(dp < 1e-12 && da < 1e-12);
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_of_fk() {
    let h = 1e-6;
    for r in robots() {
        let mut rng = SplitMix64::new(3);
        for _ in 0..200 {
            let q = random_q(&r, &mut rng);
            let j = r.jacobian(&q);
            let t0 = r.fk(&q);
            for c in 0..r.dof() {
                let mut qp = q;
                let mut qm = q;
                qp[c] += h;
                qm[c] -= h;
                let (tp, tm) = (r.fk(&qp), r.fk(&qm));
                let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                // ω from the relative rotation R(q+h)·R(q−h)ᵀ, as a scaled axis in world.
                let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
                for k in 0..3 {
                    assert!((j[(k, c)] - v[k]).abs() < 1e-7, "{} v col {c}", r.name);
                    assert!((j[(k + 3, c)] - w[k]).abs() < 1e-7, "{} w col {c}", r.name);
                }
            }
            let _ = t0;
        }
    }
}

#[test]
fn manipulability_vanishes_at_the_wrist_singularity() {
    let r = puma();
    let q = Joints::from([0.3, 0.5, -1.0, 0.2, 0.0, 0.4]);
    assert!(r.manipulability(&q) < 1e-12);
    let q = Joints::from([0.3, 0.5, -1.0, 0.2, 0.6, 0.4]);
    assert!(r.manipulability(&q) > 1e-3);
}

fn same_angles(a: &Joints, b: &Joints, tol: f64) -> bool {
    a.len() == b.len() && (0..a.len()).all(|i| wrap(a[i] - b[i]).abs() < tol)
}

#[test]
fn ik_round_trips_thousands_of_configurations_on_every_branch() {
    // Every closed-form robot: the DH built-ins and the UR5e from its URDF.
    for r in robots().into_iter().filter(|r| r.solver.dh().is_some()) {
        let mut rng = SplitMix64::new(42);
        let mut branches = HashSet::new();
        let mut found_self = 0;
        let n = 3000;
        for _ in 0..n {
            let q = random_q(&r, &mut rng);
            let target = r.fk(&q);
            let seed = random_q(&r, &mut rng);
            let sols = r.ik(&target, &seed).expect("a pose from FK is reachable");
            assert!(sols.len() <= 8);
            for w in sols.windows(2) {
                assert!(
                    w[0].distance_to_seed <= w[1].distance_to_seed,
                    "ordered by seed distance"
                );
            }
            for s in &sols {
                let (dp, da) = pose::distance(&r.fk(&s.q), &target);
                assert!(
                    dp < 1e-9 && da < 1e-9,
                    "{}: FK(IK) residual {dp:e} m {da:e} rad",
                    r.name
                );
                assert!(r.within_limits(&s.q, 1e-12));
                branches.insert((
                    s.branch.expect("closed form").shoulder as u8,
                    s.branch.expect("closed form").elbow as u8,
                    s.branch.expect("closed form").wrist as u8,
                ));
            }
            for (i, a) in sols.iter().enumerate() {
                for b in &sols[i + 1..] {
                    assert!(!same_angles(&a.q, &b.q, 1e-9), "duplicate solutions");
                }
            }
            if sols.iter().any(|s| same_angles(&s.q, &q, 1e-7)) {
                found_self += 1;
            }
        }
        // The original configuration is always among the solutions (random q is never exactly
        // singular).
        assert_eq!(found_self, n, "{}: original q recovered", r.name);
        assert_eq!(
            branches.len(),
            8,
            "{}: every branch seen: {branches:?}",
            r.name
        );
    }
}

#[test]
fn unlimited_ik_returns_eight_distinct_solutions_for_a_generic_pose() {
    let r = puma();
    let q = Joints::from([0.4, 0.3, -0.6, 0.5, 0.7, -0.2]);
    let raw = r.ik_unlimited(&r.fk(&q), &q).expect("reachable");
    assert_eq!(raw.len(), 8);
    let set: HashSet<_> = raw
        .iter()
        .map(|(_, b, _)| (b.shoulder as u8, b.elbow as u8, b.wrist as u8))
        .collect();
    assert_eq!(set.len(), 8);
    for (s, _, _) in &raw {
        let (dp, da) = pose::distance(&r.fk(&Joints::from(*s)), &r.fk(&q));
        assert!(dp < 1e-9 && da < 1e-9);
    }
}

#[test]
fn ik_reports_out_of_reach_poses() {
    let r = puma();
    let far = pose::from_xyz_rpy([2.0, 0.3, 0.8], [0.0, 0.0, 0.0]);
    match r.ik(&far, &r.home) {
        Err(IkError::OutOfReach { shortfall, .. }) => {
            // The wrist centre is 2 m out; the arm reaches a2 + √(a3² + d4²) from the shoulder.
            assert!(shortfall > 0.9 && shortfall < 1.2, "shortfall {shortfall}");
        }
        other => panic!("expected OutOfReach, got {other:?}"),
    }
    // Inside the cylinder of radius d3 around axis 1.
    let inside = pose::from_xyz_rpy([0.05, 0.0, 1.0], [0.0, 0.0, 0.0]);
    assert!(matches!(
        r.ik(&inside, &r.home),
        Err(IkError::OutOfReach { .. })
    ));
    let nan = pose::from_xyz_rpy([f64::NAN, 0.0, 1.0], [0.0, 0.0, 0.0]);
    assert!(r.ik(&nan, &r.home).is_err());
}

/// Whether `theta` (or an equivalent a whole number of turns away) lies inside `lo..=hi`:
/// the oracle the limit handling of IK is checked against, written without rpar's helpers.
fn admissible(theta: f64, lo: f64, hi: f64) -> bool {
    (-3..=3).any(|k| {
        let v = theta + f64::from(k) * std::f64::consts::TAU;
        v >= lo - 1e-9 && v <= hi + 1e-9
    })
}

#[test]
fn ik_returns_exactly_the_branches_inside_the_limits() {
    let r = puma();
    let limits: Vec<(f64, f64)> = r.links.iter().map(|l| l.limits).collect();
    // q5 = 150° is past the ±100° limit; the flipped wrist has q5 = −150°, also past, so some
    // branches are refused; the rest of the poses are ordinary.
    let poses = [
        Joints::from([0.2, 0.4, -0.5, 0.0, 150f64.to_radians(), 0.0]),
        Joints::from([0.3, -0.6, 0.9, 0.4, 0.7, -0.2]),
        Joints::from([-1.2, 0.3, 0.2, -2.0, -1.3, 2.5]),
    ];
    let mut refused_somewhere = false;
    for q in poses {
        let t = r.fk(&q);
        let raw = r.ik_unlimited(&t, &r.home).expect("reachable");
        let inside = raw
            .iter()
            .filter(|(th, _, _)| (0..6).all(|i| admissible(th[i], limits[i].0, limits[i].1)))
            .count();
        refused_somewhere |= inside < raw.len();
        match r.ik(&t, &r.home) {
            Ok(sols) => {
                assert_eq!(
                    sols.len(),
                    inside,
                    "every branch inside the limits, and only those"
                );
                for s in &sols {
                    for (i, &(lo, hi)) in limits.iter().enumerate() {
                        assert!(
                            s.q[i] >= lo - 1e-12 && s.q[i] <= hi + 1e-12,
                            "joint {} at {} is outside {lo}..{hi}",
                            i + 1,
                            s.q[i],
                        );
                    }
                    let (dp, da) = pose::distance(&r.fk(&s.q), &t);
                    assert!(dp < 1e-9 && da < 1e-9);
                }
            }
            Err(IkError::JointLimits { candidates, .. }) => {
                assert_eq!(inside, 0, "refused although {inside} branches are inside");
                assert_eq!(candidates, raw.len());
            }
            Err(e) => panic!("unexpected {e}"),
        }
    }
    assert!(
        refused_somewhere,
        "the first pose has branches past the limits"
    );
}

#[test]
fn within_limits_agrees_with_the_limits_joint_by_joint() {
    let r = puma();
    let mut rng = SplitMix64::new(11);
    for _ in 0..2000 {
        let q = Joints::from_fn(6, |_| rng.range(-4.0, 4.0));
        let explicit = r
            .links
            .iter()
            .enumerate()
            .all(|(i, l)| q[i] >= l.limits.0 && q[i] <= l.limits.1);
        assert_eq!(r.within_limits(&q, 0.0), explicit, "{q:?}");
    }
}

#[test]
fn ik_flags_singularities_and_still_reaches_the_pose() {
    let r = puma();
    // Wrist singular: q5 = 0; θ4 is kept at the seed and θ6 absorbs the rest.
    let q = Joints::from([0.3, 0.5, -1.0, 0.7, 0.0, -0.4]);
    let t = r.fk(&q);
    let seed = Joints::from([0.3, 0.5, -1.0, 0.1, 0.1, 0.0]);
    let sols = r.ik(&t, &seed).expect("reachable");
    assert!(sols[0].singular.wrist);
    assert!((sols[0].q[3] - 0.1).abs() < 1e-12, "θ4 held at the seed");
    for s in &sols {
        let (dp, da) = pose::distance(&r.fk(&s.q), &t);
        assert!(dp < 1e-9 && da < 1e-9);
    }
    // Elbow singular: forearm straight out (q3 = −90° + atan2(a3, d4) aligns a3 and d4).
    let q3 = -FRAC_PI_2 + 0.0203f64.atan2(0.4318);
    let q = Joints::from([0.0, 0.2, q3, 0.0, 0.5, 0.0]);
    let sols = r.ik(&r.fk(&q), &q).expect("reachable");
    assert!(sols.iter().all(|s| s.singular.elbow));
    // Shoulder singular: upper arm up and the forearm leaning back until the wrist centre is
    // on the circle of radius d3 about axis 1 (a3·sin θ3 + d4·cos θ3 = 0).
    let q = Joints::from([0.0, FRAC_PI_2, (-0.4318f64).atan2(0.0203), 0.0, 0.5, 0.0]);
    let t = r.fk(&q);
    let sols = r.ik(&t, &q).expect("reachable");
    assert!(sols.iter().all(|s| s.singular.shoulder));
    for s in &sols {
        let (dp, da) = pose::distance(&r.fk(&s.q), &t);
        assert!(dp < 1e-9 && da < 1e-9);
    }
}

#[test]
fn ik_branch_labels_match_the_geometry() {
    let r = puma();
    // A typical table-top pose: shoulder in front, elbow above the shoulder–wrist line.
    let q = Joints::from([0.0, 0.6, -2.2, 0.0, 0.5, 0.0]);
    let sols = r.ik(&r.fk(&q), &q).expect("reachable");
    let me = sols
        .iter()
        .find(|s| same_angles(&s.q, &q, 1e-7))
        .expect("found");
    assert_eq!(me.branch.expect("closed form").shoulder, Shoulder::Front);
    // The elbow (DH frame 2 origin) is above the line from DH frame 1 to the wrist centre;
    // DH frame i is link frame i followed by Tx(a_i)·Rx(α_i).
    let f = r.fk_frames(&q);
    let dh = r.solver.dh().expect("closed form").dh;
    let origin = |i: usize| (f.links[i] * dh[i - 1].after_joint()).translation.vector;
    let (o1, o2, pw) = (origin(1), origin(2), origin(5));
    let line = (pw - o1).normalize();
    let off = (o2 - o1) - line * (o2 - o1).dot(&line);
    assert_eq!(
        me.branch.expect("closed form").elbow,
        if off.z > 0.0 { Elbow::Up } else { Elbow::Down }
    );
    assert_eq!(me.branch.expect("closed form").wrist, Wrist::Positive);
}
