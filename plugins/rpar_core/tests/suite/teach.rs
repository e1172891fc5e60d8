//! Probe-driven teaching against independent truth: FK of the result equals the target when it
//! is reachable, refused targets leave the joints untouched, and crossing a wrist singularity
//! never makes a joint move faster than its speed limit.

use crate::common;

use rpar_core::rng::SplitMix64;
use rpar_core::teach::{TeachSettings, TeachState, teach_step};
use rpar_core::{Joints, RobotModel, pose};

use common::random_q;

fn puma() -> RobotModel {
    RobotModel::load("puma560").expect("built-in")
}

/// No joint turned faster than its speed limit from `q0` to `q1` in `dt`.
fn assert_within_speed(r: &RobotModel, q0: &Joints, q1: &Joints, dt: f64, what: &str) {
    let vmax = r.vmax();
    for j in 0..r.dof() {
        let v = (q1 - q0)[j].abs() / dt;
        assert!(
            v <= vmax[j] * (1.0 + 1e-9),
            "{what}: joint {} at {v} rad/s",
            j + 1
        );
    }
}

#[test]
fn a_small_target_move_is_followed_exactly() {
    let r = puma();
    let s = TeachSettings::default();
    let mut rng = SplitMix64::new(3);
    let mut checked = 0;
    for _ in 0..300 {
        let q = random_q(&r, &mut rng);
        if r.manipulability(&q) < 0.02 {
            continue;
        }
        let target = pose::from_xyz_rpy([0.01, -0.005, 0.008], [0.02, -0.01, 0.015]) * r.fk(&q);
        let step = teach_step(&r, &q, &target, 1.0, &s);
        if step.state.refused() {
            continue; // the nudge left the workspace or the limits
        }
        let (dp, da) = pose::distance(&r.fk(&step.q), &target);
        if let TeachState::Tracking | TeachState::AtLimit { .. } = step.state {
            assert!(dp < 1e-9 && da < 1e-9, "{dp} {da}");
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn an_unreachable_target_leaves_the_robot_where_it_was() {
    let r = puma();
    let q = r.home;
    let far = pose::from_xyz_rpy([2.5, 0.0, 0.5], [0.0, 0.0, 0.0]);
    let step = teach_step(&r, &q, &far, 0.1, &TeachSettings::default());
    assert!(
        matches!(step.state, TeachState::OutOfReach { .. }),
        "{:?}",
        step.state
    );
    assert_eq!(step.q, q);
}

#[test]
fn a_target_past_the_limits_is_refused() {
    let r = puma();
    let mut rng = SplitMix64::new(11);
    // Poses of configurations outside the limits until one has no solution inside them.
    let mut found = false;
    for _ in 0..2000 {
        let mut q = random_q(&r, &mut rng);
        let j = (rng.next_u64() % 3) as usize;
        let (lo, hi) = r.links[j].limits;
        q[j] = if rng.unit() < 0.5 { lo - 0.3 } else { hi + 0.3 };
        let target = r.fk(&q);
        if r.ik(&target, &r.home).is_ok() {
            continue;
        }
        let step = teach_step(&r, &r.home, &target, 0.1, &TeachSettings::default());
        match step.state {
            TeachState::PastLimit { .. } | TeachState::OutOfReach { .. } => {}
            other => panic!("{other:?}"),
        }
        assert_eq!(step.q, r.home);
        found = true;
        break;
    }
    assert!(found);
}

#[test]
fn crossing_the_wrist_singularity_never_jumps() {
    let r = puma();
    let s = TeachSettings::default();
    let dt = 1.0 / 30.0;
    // Sweep θ5 through zero: the tool turns smoothly, but exact IK would flip θ4 and θ6 by π.
    let q_of = |t5: f64| Joints::from([0.3, 0.5, -1.0, 0.7, t5, -0.4]);
    let mut q = q_of(0.3);
    let n = 90;
    for i in 0..=n {
        let t5 = 0.3 - 0.6 * f64::from(i) / f64::from(n);
        let target = r.fk(&q_of(t5));
        let step = teach_step(&r, &q, &target, dt, &s);
        assert!(!step.state.refused());
        assert_within_speed(&r, &q, &step.q, dt, "sweep");
        q = step.q;
    }
    // Holding the final target, the robot settles on it.
    let target = r.fk(&q_of(-0.3));
    for _ in 0..200 {
        q = teach_step(&r, &q, &target, dt, &s).q;
    }
    let (dp, da) = pose::distance(&r.fk(&q), &target);
    assert!(dp < 1e-6 && da < 1e-6, "{dp} {da}");
}

#[test]
fn a_distant_target_is_approached_at_joint_speed() {
    let r = puma();
    let s = TeachSettings::default();
    let dt = 0.02;
    let q0 = r.home;
    let mut q1 = q0;
    q1[0] += 0.3;
    let step = teach_step(&r, &q0, &r.fk(&q1), dt, &s);
    let TeachState::Approaching { position_error, .. } = step.state else {
        panic!("{:?}", step.state);
    };
    assert!(position_error > 0.01);
    let moved = (step.q - q0)[0];
    assert!((moved - r.vmax()[0] * dt).abs() < 1e-12, "{moved}");
}

#[test]
fn passing_near_the_wrist_singularity_creeps_without_swinging_the_tool() {
    let r = puma();
    let s = TeachSettings::default();
    let dt = 1.0 / 30.0;
    for delta in [0.001f64, 0.003, 0.01, 0.03] {
        // The tool's z axis sweeps along a line that passes δ from the forearm's axis. The
        // wrist's rotation vector, (−δ, t, 0), is smooth in t, but exact IK turns θ4 and θ6 by
        // almost π within a few frames as t passes 0.
        let q_of = |t: f64| {
            let phi = delta.atan2(t);
            Joints::from([0.3, 0.5, -1.0, 0.7 + phi, t.hypot(delta), -0.4 - phi])
        };
        let n = 90;
        let mut q = q_of(-0.3);
        let mut creeps = 0;
        for i in 0..=n {
            let t = -0.3 + 0.6 * f64::from(i) / f64::from(n);
            let target = r.fk(&q_of(t));
            let step = teach_step(&r, &q, &target, dt, &s);
            if let TeachState::Approaching { damped: true, .. } = step.state {
                creeps += 1;
            }
            assert_within_speed(&r, &q, &step.q, dt, &format!("δ {delta}"));
            q = step.q;
            let (dp, da) = pose::distance(&r.fk(&q), &target);
            assert!(
                dp < 0.015 && da < 0.02,
                "δ {delta}, frame {i}: {dp} m, {da} rad"
            );
        }
        assert!(
            creeps > 0,
            "δ {delta}: exact IK all along, the test missed the singularity"
        );
        let target = r.fk(&q_of(0.3));
        for _ in 0..200 {
            q = teach_step(&r, &q, &target, dt, &s).q;
        }
        let (dp, da) = pose::distance(&r.fk(&q), &target);
        assert!(dp < 1e-6 && da < 1e-6, "δ {delta}: settled {dp} {da}");
    }
}

#[test]
fn a_first_target_far_from_home_is_reached_whatever_the_frame_times() {
    // The default scene: the probe face up in front of an IRB 120 at home, the tool 10 cm below
    // the marker, pointing down. Its nearest solution turns θ6 by 170°. Frame times and tracking
    // noise vary from run to run, and every run must end on the target, not held at a limit.
    let r = RobotModel::load("irb120").expect("built-in");
    let s = TeachSettings::default();
    let probe = pose::from_xyz_rpy([0.36, 0.06, 0.42], [0.0, 0.0, 20f64.to_radians()]);
    let tip = pose::from_xyz_rpy([0.0, 0.0, -0.1], [std::f64::consts::PI, 0.0, 0.0]);
    let target = probe * tip;
    for seed in 0..40 {
        let mut rng = SplitMix64::new(seed);
        let mut q = r.home;
        for frame in 0..400 {
            let dt = rng.range(0.01, 0.3);
            let noise = pose::from_xyz_rpy(
                [
                    rng.normal() * 5e-4,
                    rng.normal() * 5e-4,
                    rng.normal() * 5e-4,
                ],
                [
                    rng.normal() * 3e-3,
                    rng.normal() * 3e-3,
                    rng.normal() * 3e-3,
                ],
            );
            let step = teach_step(&r, &q, &(noise * target), dt, &s);
            assert!(
                !step.state.refused(),
                "seed {seed}, frame {frame}: {:?}",
                step.state
            );
            assert_within_speed(&r, &q, &step.q, dt, &format!("seed {seed}"));
            q = step.q;
        }
        let step = teach_step(&r, &q, &target, 0.1, &s);
        assert!(
            matches!(step.state, TeachState::Tracking),
            "seed {seed}: {:?} at {:?}",
            step.state,
            step.q.as_slice()
        );
        let (dp, da) = pose::distance(&r.fk(&step.q), &target);
        assert!(dp < 1e-9 && da < 1e-9, "seed {seed}: {dp} {da}");
    }
}
