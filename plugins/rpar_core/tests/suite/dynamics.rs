//! The torque module against independent truth: the Robotics Toolbox's published `gravload`,
//! the numerical gradient of the potential energy, and the power balance of the full
//! Newton–Euler dynamics against energy computed from finite differences of FK.

use crate::common;

use std::f64::consts::{FRAC_PI_4, PI};

use nalgebra::{Point3, Vector3};
use rpar_core::dynamics::{cumulative_effort, path_effort, segment_effort};
use rpar_core::rng::SplitMix64;
use rpar_core::{Joints, RobotModel};

use common::{random_q, robots};

#[test]
fn puma_gravload_at_qn_matches_the_toolbox() {
    let r = RobotModel::load("puma560").expect("puma560");
    let qn = Joints::from([0.0, FRAC_PI_4, PI, 0.0, FRAC_PI_4, 0.0]);
    let tau = r.gravity_torque(&qn);
    let published = [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0];
    for j in 0..6 {
        // The toolbox prints four decimals.
        assert!(
            (tau[j] - published[j]).abs() < 5e-5,
            "joint {}: {} vs {}",
            j + 1,
            tau[j],
            published[j]
        );
    }
}

#[test]
fn gravity_torque_is_the_gradient_of_potential_energy() {
    let h = 1e-5;
    for r in robots() {
        let mut rng = SplitMix64::new(11);
        for _ in 0..300 {
            let q = random_q(&r, &mut rng);
            let tau = r.gravity_torque(&q);
            for j in 0..r.dof() {
                let mut qp = q;
                let mut qm = q;
                qp[j] += h;
                qm[j] -= h;
                let grad = (r.potential_energy(&qp) - r.potential_energy(&qm)) / (2.0 * h);
                assert!(
                    (tau[j] - grad).abs() < 1e-6,
                    "{} joint {}: {} vs {}",
                    r.name,
                    j + 1,
                    tau[j],
                    grad
                );
            }
        }
    }
}

/// Kinetic energy from finite differences of FK only: `Σ ½ m |v_c|² + ½ ωᵀ I ω`.
fn kinetic_energy(r: &RobotModel, q: &dyn Fn(f64) -> Joints, t: f64) -> f64 {
    let h = 1e-6;
    let (fp, fm) = (r.fk_frames(&q(t + h)), r.fk_frames(&q(t - h)));
    let f0 = r.fk_frames(&q(t));
    let mut ke = 0.0;
    for i in 0..r.dof() {
        let l = &r.links[i];
        let cp = fp.links[i + 1] * Point3::from(l.com);
        let cm = fm.links[i + 1] * Point3::from(l.com);
        let v = (cp - cm) / (2.0 * h);
        let w = (fp.links[i + 1].rotation * fm.links[i + 1].rotation.inverse()).scaled_axis()
            / (2.0 * h);
        let rot = f0.links[i + 1].rotation.to_rotation_matrix();
        let iw = rot.matrix() * l.inertia * rot.matrix().transpose();
        ke += 0.5 * l.mass * v.norm_squared() + 0.5 * w.dot(&(iw * w));
    }
    ke
}

#[test]
fn newton_euler_torques_balance_the_rate_of_energy() {
    // Along q(t) = q0 + A·sin(ωt), the power τ·q̇ equals d/dt (kinetic + potential energy).
    for r in robots() {
        let mut rng = SplitMix64::new(5);
        let q0 = random_q(&r, &mut rng);
        let amp = Joints::from_fn(r.dof(), |_| rng.range(0.2, 0.6));
        let om = Joints::from_fn(r.dof(), |_| rng.range(0.5, 2.0));
        let q = |t: f64| q0 + amp.component_mul(&om.map(|w| (w * t).sin()));
        let qd = |t: f64| amp.component_mul(&om.component_mul(&om.map(|w| (w * t).cos())));
        let qdd = |t: f64| {
            -amp.component_mul(&om.component_mul(&om.component_mul(&om.map(|w| (w * t).sin()))))
        };
        for k in 0..20 {
            let t = 0.1 * k as f64;
            let tau = r.rne(&q(t), &qd(t), &qdd(t));
            let power = tau.dot(&qd(t));
            let h = 1e-4;
            let e = |t: f64| kinetic_energy(&r, &q, t) + r.potential_energy(&q(t));
            let de = (e(t + h) - e(t - h)) / (2.0 * h);
            let scale = power.abs().max(1.0);
            assert!(
                (power - de).abs() < 1e-4 * scale,
                "{} t={t}: τ·q̇ = {power}, dE/dt = {de}",
                r.name
            );
        }
    }
}

#[test]
fn rne_at_rest_is_the_gravity_torque_and_scales_with_gravity() {
    let mut r = RobotModel::load("kr6r900").expect("kr6");
    let q = Joints::from([0.1, 0.2, -0.3, 0.4, 0.5, 0.6]);
    let z = Joints::zeros(6);
    assert!((r.rne(&q, &z, &z) - r.gravity_torque(&q)).norm() < 1e-12);
    let g1 = r.gravity_torque(&q);
    r.gravity = Vector3::new(0.0, 0.0, -2.0 * 9.81);
    assert!((r.gravity_torque(&q) - 2.0 * g1).norm() < 1e-9);
    r.gravity = Vector3::zeros();
    assert!(r.gravity_torque(&q).norm() < 1e-12);
}

/// The segment effort the beam search ranks by, worked out only for the joints that move, is
/// the full formula `Σ_j |τ_g,j(q̄)·Δq_j|` with every torque from the full RNE, to the bit:
/// for one-joint moves (the beam's lattice steps), several joints and every joint, on every
/// built-in robot, and zero for no move.
#[test]
fn the_segment_effort_is_the_full_rne_formula_to_the_bit() {
    for r in robots() {
        let mut rng = SplitMix64::new(5);
        let n = r.dof();
        for trial in 0..600 {
            let a = random_q(&r, &mut rng);
            let mut b = a;
            match trial % 3 {
                0 => b[trial % n] += rng.range(-0.1, 0.1),
                1 => {
                    for j in (trial % n..n).step_by(2) {
                        b[j] += rng.range(-0.1, 0.1);
                    }
                }
                _ => b = random_q(&r, &mut rng),
            }
            let mid = (a + b) * 0.5;
            let full = r
                .rne(&mid, &Joints::zeros(n), &Joints::zeros(n))
                .component_mul(&(b - a))
                .abs()
                .sum();
            let fast = segment_effort(&r, &a, &b);
            assert_eq!(fast.to_bits(), full.to_bits(), "{} {a:?} → {b:?}", r.name);
            assert!(fast > 0.0 || full == 0.0);
        }
        assert_eq!(segment_effort(&r, &r.home, &r.home), 0.0);
    }
}

#[test]
fn path_net_work_equals_the_change_in_potential_energy() {
    let r = RobotModel::load("puma560").expect("puma560");
    let a = Joints::from([0.0, 0.2, -0.4, 0.0, 0.3, 0.0]);
    let b = Joints::from([1.0, 1.1, -2.0, 0.5, -0.4, 1.0]);
    let n = 400;
    let path: Vec<Joints> = (0..=n)
        .map(|i| a + (b - a) * (i as f64 / n as f64))
        .collect();
    let e = path_effort(&r, &path);
    let dv = r.potential_energy(&b) - r.potential_energy(&a);
    assert!(
        (e.net_work - dv).abs() < 1e-4 * dv.abs().max(1.0),
        "{} vs {}",
        e.net_work,
        dv
    );
    assert!(e.effort >= e.net_work.abs() - 1e-12);
    // A there-and-back path does no net work but real effort.
    let mut round = path.clone();
    round.extend(path.iter().rev().skip(1));
    let e2 = path_effort(&r, &round);
    assert!(e2.net_work.abs() < 1e-9);
    assert!((e2.effort - 2.0 * e.effort).abs() < 1e-9);
    for j in 0..6 {
        let peak = path
            .iter()
            .map(|q| r.gravity_torque(q)[j].abs())
            .fold(0.0, f64::max);
        assert!(e.peak_torque[j] >= peak - 1e-12);
    }
}

/// The cumulative effort (the one curve the playback and the joint-profile plots draw) starts at
/// 0, never falls, ends at the path's effort, and on a monotone one-joint climb its every value
/// is the work against gravity so far, the change in potential energy.
#[test]
fn the_cumulative_effort_ends_at_the_path_effort_and_on_a_climb_is_the_potential_gained() {
    for r in robots() {
        let mut rng = SplitMix64::new(11);
        let path: Vec<Joints> = (0..40).map(|_| random_q(&r, &mut rng)).collect();
        let c = cumulative_effort(&r, &path);
        assert_eq!(c.len(), path.len());
        assert_eq!(c[0], 0.0);
        assert!(c.windows(2).all(|w| w[1] >= w[0]), "{}", r.name);
        let total = path_effort(&r, &path).effort;
        let last = c[c.len() - 1];
        assert!(
            (last - total).abs() <= 1e-9 * total.max(1.0),
            "{}: {last} vs {total}",
            r.name
        );
    }
    // The PUMA's shoulder turning the arm one way until gravity's torque on it changes sign:
    // up to there the effort is |work against gravity| = |ΔV| at every sample.
    let r = RobotModel::load("puma560").expect("puma560");
    let a = Joints::from([0.0, -1.2, 0.0, 0.0, 0.0, 0.0]);
    let b = Joints::from([0.0, 1.2, 0.0, 0.0, 0.0, 0.0]);
    let n = 2400;
    let full: Vec<Joints> = (0..=n)
        .map(|i| a + (b - a) * (i as f64 / n as f64))
        .collect();
    let sign = r.gravity_torque(&full[0])[1].signum();
    let path: Vec<Joints> = full
        .into_iter()
        .take_while(|q| r.gravity_torque(q)[1].signum() == sign)
        .collect();
    assert!(path.len() > 400, "a climb of {} samples only", path.len());
    let c = cumulative_effort(&r, &path);
    for i in (0..path.len()).step_by(100) {
        let dv = (r.potential_energy(&path[i]) - r.potential_energy(&a)).abs();
        assert!(
            (c[i] - dv).abs() < 1e-5 * dv.max(1.0),
            "sample {i}: {} vs ΔV {dv}",
            c[i]
        );
    }
    assert!(
        c[path.len() - 1] > 1.0,
        "the climb gains {} J only",
        c[path.len() - 1]
    );
}
