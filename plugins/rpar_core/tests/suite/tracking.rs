//! Camera-independent tracking against independent truth: frame composition round trips,
//! IPPE disambiguation, smoothing that lowers noise without lagging a move, stale and lost
//! markers that return without a jump, a frozen world without the base marker, and pivot
//! calibration recovering a known tip offset.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector3};
use rpar_core::pose::{self, Pose};
use rpar_core::rng::SplitMix64;
use rpar_core::tracking::{
    MarkerMap, MarkerRole, MarkerSpec, MarkerStatus, MarkerTrack, OneEuroSettings, PoseFilter,
    TrackSettings, Tracker, choose_ippe, in_base, pivot_calibration,
};

fn map() -> MarkerMap {
    MarkerMap {
        dictionary: "DICT_4X4_50".into(),
        markers: vec![
            MarkerSpec {
                id: 0,
                role: MarkerRole::Base,
                size: 0.08,
                tip: None,
            },
            MarkerSpec {
                id: 1,
                role: MarkerRole::Probe,
                size: 0.05,
                tip: Some([0.0, 0.0, -0.12]),
            },
        ],
    }
}

#[test]
fn base_frame_composition_round_trips() {
    let mut rng = SplitMix64::new(1);
    for _ in 0..100 {
        let cb = pose::from_xyz_rpy(
            [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(0.3, 2.0),
            ],
            [
                rng.range(-3.0, 3.0),
                rng.range(-1.5, 1.5),
                rng.range(-3.0, 3.0),
            ],
        );
        let bx = pose::from_xyz_rpy(
            [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ],
            [
                rng.range(-3.0, 3.0),
                rng.range(-1.5, 1.5),
                rng.range(-3.0, 3.0),
            ],
        );
        let cx = cb * bx;
        let (dp, da) = pose::distance(&in_base(&cb, &cx), &bx);
        assert!(dp < 1e-12 && da < 1e-12);
    }
    assert!(map().validate().is_ok());
    let mut bad = map();
    bad.markers[1].tip = None;
    assert!(
        bad.validate()
            .expect_err("probe tip")
            .to_string()
            .contains("tip")
    );
    bad.markers[1].role = MarkerRole::Base;
    assert!(bad.validate().is_err());
}

#[test]
fn the_ippe_solution_consistent_with_the_previous_frame_wins() {
    let true_pose = pose::from_xyz_rpy([0.0, 0.0, 0.5], [0.3, 0.1, 0.0]);
    let flipped = pose::from_xyz_rpy([0.0, 0.0, 0.5], [-0.3, -0.1, 0.0]);
    // Flipped has a slightly lower reprojection error (noise), but the previous frame decides.
    assert_eq!(
        choose_ippe(&[(flipped, 0.41), (true_pose, 0.43)], Some(&true_pose)),
        1
    );
    assert_eq!(
        choose_ippe(&[(true_pose, 0.43), (flipped, 0.41)], Some(&true_pose)),
        0
    );
    // With no history, the reprojection error decides.
    assert_eq!(choose_ippe(&[(true_pose, 0.9), (flipped, 0.2)], None), 1);
}

#[test]
fn the_one_euro_filter_smooths_noise_and_follows_motion() {
    let mut rng = SplitMix64::new(2);
    let mut f = PoseFilter::new(OneEuroSettings::default());
    let (mut raw_var, mut out_var) = (0.0, 0.0);
    for i in 0..300 {
        let t = i as f64 / 30.0;
        let m = Pose::translation(
            0.3 + rng.normal() * 0.002,
            rng.normal() * 0.002,
            0.5 + rng.normal() * 0.002,
        );
        let o = f.filter(&m, t);
        if i > 30 {
            raw_var += (m.translation.vector - Vector3::new(0.3, 0.0, 0.5)).norm_squared();
            out_var += (o.translation.vector - Vector3::new(0.3, 0.0, 0.5)).norm_squared();
        }
    }
    assert!(
        out_var < 0.25 * raw_var,
        "at rest the noise drops: {out_var} vs {raw_var}"
    );
    // A steady 0.3 m/s move: the lag stays small.
    let mut f = PoseFilter::new(OneEuroSettings::default());
    let mut lag = 0.0;
    for i in 0..90 {
        let t = i as f64 / 30.0;
        let m = Pose::translation(0.3 * t, 0.0, 0.5);
        lag = (f.filter(&m, t).translation.x - 0.3 * t).abs();
    }
    assert!(lag < 0.01, "lag {lag} m at 0.3 m/s");
}

#[test]
fn a_lost_marker_goes_stale_then_lost_and_returns_without_a_jump() {
    let mut track = MarkerTrack::new(TrackSettings::default());
    let a = Pose::translation(0.1, 0.0, 0.6);
    let dt = 1.0 / 30.0;
    let mut t = 0.0;
    for _ in 0..30 {
        track.update(Some(&a), t);
        t += dt;
    }
    let (held, status) = track.update(None, t);
    assert!(matches!(status, MarkerStatus::Stale { .. }));
    assert!(
        pose::distance(&held.expect("held"), &a).0 < 1e-9,
        "the last pose is held"
    );
    for _ in 0..30 {
        t += dt;
        track.update(None, t);
    }
    let (held, status) = track.update(None, t);
    assert!(matches!(status, MarkerStatus::Lost { age } if age > 0.5));
    assert!(pose::distance(&held.expect("held"), &a).0 < 1e-9);
    // It comes back 8 cm and 30° away: the output moves there smoothly.
    let b = Pose::from_parts(
        nalgebra::Translation3::new(0.18, 0.0, 0.6),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
    );
    let mut prev = held.expect("held");
    let mut largest = 0.0f64;
    for _ in 0..40 {
        t += dt;
        let (out, status) = track.update(Some(&b), t);
        assert_eq!(status, MarkerStatus::Seen);
        let out = out.expect("pose");
        largest = largest.max(pose::distance(&out, &prev).0);
        prev = out;
    }
    assert!(
        largest < 0.02,
        "largest step per frame {largest} m of an 8 cm return"
    );
    assert!(pose::distance(&prev, &b).0 < 1e-3, "it arrives");
}

#[test]
fn without_the_base_the_world_freezes_and_says_so() {
    let mut tracker = Tracker::new(map(), TrackSettings::default());
    let cam_t_base = pose::from_xyz_rpy([0.0, 0.1, 0.8], [3.0, 0.0, 0.2]);
    let base_t_probe = pose::from_xyz_rpy([0.3, 0.1, 0.2], [0.0, 0.5, 0.0]);
    let mut t = 0.0;
    let mut frame = None;
    for _ in 0..10 {
        let mut d = BTreeMap::new();
        d.insert(0, cam_t_base);
        d.insert(1, cam_t_base * base_t_probe);
        frame = Some(tracker.update(&d, t));
        t += 1.0 / 30.0;
    }
    let f = frame.expect("frame");
    assert!(!f.base_frozen);
    let tip = f.probe_tip.expect("tip");
    let want = base_t_probe * nalgebra::Point3::new(0.0, 0.0, -0.12);
    assert!((tip - want.coords).norm() < 1e-9);
    // Only the probe is seen now; it moved 5 cm in base coordinates.
    let moved = Pose::translation(0.05, 0.0, 0.0) * base_t_probe;
    let mut d = BTreeMap::new();
    d.insert(1, cam_t_base * moved);
    let f = tracker.update(&d, t);
    assert!(f.base_frozen, "the user is told");
    let probe = f.markers.iter().find(|m| m.id == 1).expect("probe");
    assert!(
        probe.base_t_marker.is_some(),
        "poses still come in the frozen base frame"
    );
    let base = f.markers.iter().find(|m| m.id == 0).expect("base");
    assert!(matches!(base.status, MarkerStatus::Stale { .. }));
}

#[test]
fn pivot_calibration_recovers_a_known_tip() {
    let mut rng = SplitMix64::new(3);
    let tip = Vector3::new(0.01, -0.005, -0.13);
    let pivot = Vector3::new(0.2, 0.1, 0.6);
    let poses: Vec<Pose> = (0..60)
        .map(|_| {
            let r = UnitQuaternion::from_euler_angles(
                rng.range(-0.6, 0.6),
                rng.range(-0.6, 0.6),
                rng.range(-3.0, 3.0),
            );
            let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.0005;
            let p = pivot - r * tip + noise;
            Pose::from_parts(p.into(), r)
        })
        .collect();
    let res = pivot_calibration(&poses).expect("solvable");
    assert!((res.tip - tip).norm() < 0.001, "tip {:?}", res.tip);
    assert!((res.pivot - pivot).norm() < 0.001);
    assert!(res.rms_residual < 0.0015 && res.rms_residual > 0.0001);
    // Pure translations cannot determine the tip.
    let flat: Vec<Pose> = (0..10)
        .map(|i| Pose::translation(f64::from(i) * 0.01, 0.0, 0.5))
        .collect();
    assert!(pivot_calibration(&flat).is_none());
}
