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
                tip: Some([0.0, 0.0, -0.12]),
                pivot_rms: None,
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

/// The ArUco library's layout YAML (wrapped lines and all) reads into square markers; a broken
/// entry is named by its line.
#[test]
fn aruco_layout_yaml_reads_and_bad_entries_name_their_line() {
    use rpar_core::board::parse_aruco_yaml;
    let text = "%YAML:1.0\naruco_bc_nmarkers: 2\naruco_bc_mInfoType: 1\naruco_bc_markers:\n   - { id:985, corners:[ [ -8.9699998497962952e-02,\n       -1.3650000095367432e-01, 0. ], [ -5.0700001418590546e-02,\n       -1.3650000095367432e-01, 0. ], [ -5.0700001418590546e-02,\n       -9.7500003874301910e-02, 0. ], [ -8.9699998497962952e-02,\n       -9.7500003874301910e-02, 0. ] ] }\n   - { id:838, corners:[ [ -4.29e-02, -1.365e-01, 0. ], [ -3.9e-03, -1.365e-01, 0. ], [ -3.9e-03, -9.75e-02, 0. ], [ -4.29e-02, -9.75e-02, 0. ] ] }\n";
    let path = std::path::Path::new("board.yml");
    let m = parse_aruco_yaml(text, path).expect("layout");
    assert_eq!(m.iter().map(|m| m.id).collect::<Vec<_>>(), [985, 838]);
    assert!(
        (m[0].corners[1][0] + 0.0507).abs() < 1e-8 && (m[0].corners[2][1] + 0.0975).abs() < 1e-8
    );
    let spec = rpar_core::board::BoardSpec {
        id: 2000,
        role: MarkerRole::Base,
        layout: rpar_core::board::BoardLayout::Markers(m),
        origin: None,
        tip: None,
    };
    let g = spec.geometry("board").expect("geometry");
    assert!(
        (g.marker_frames[0].0 - 0.039).abs() < 1e-6,
        "side {}",
        g.marker_frames[0].0
    );
    // The layout's y runs down the page, so the frame it stands for turns z out of the face.
    let base_t_marker = g.origin.inverse() * g.marker_frames[0].1;
    assert!((pose::z_axis(&base_t_marker) - Vector3::z()).norm() < 1e-9);
    let broken = text.replace(
        "-5.0700001418590546e-02,\n       -9.75",
        "-5.07e-02,\n       x9.75",
    );
    let e = parse_aruco_yaml(&broken, path)
        .expect_err("broken")
        .to_string();
    assert!(
        e.starts_with("board.yml:5:") && e.contains("marker 985"),
        "{e}"
    );
    let short = text.replace("aruco_bc_nmarkers: 2", "aruco_bc_nmarkers: 3");
    let e = parse_aruco_yaml(&short, path)
        .expect_err("count")
        .to_string();
    assert!(e.contains("says 3 markers, the list has 2"), "{e}");
}

/// A base board: its markers' ids may not clash with the map's, a non-square marker is named,
/// and the tracker takes B from the board with the board's origin, so markers seen with it
/// land where they are in B.
#[test]
fn a_board_as_the_base_gives_the_world_frame() {
    use rpar_core::board::{BoardLayout, BoardSpec};
    let board = BoardSpec {
        id: 100,
        role: MarkerRole::Base,
        layout: BoardLayout::Grid {
            markers_x: 3,
            markers_y: 2,
            marker: 0.04,
            separation: 0.01,
            first_id: 10,
        },
        origin: None,
        tip: None,
    };
    let mut m = MarkerMap {
        dictionary: "DICT_4X4_50".into(),
        boards: vec![board.clone()],
        markers: vec![MarkerSpec {
            id: 1,
            role: MarkerRole::Probe,
            size: 0.05,
            tip: Some([0.0, 0.0, -0.12]),
            pivot_rms: None,
        }],
    };
    m.validate().expect("valid");
    assert_eq!(m.base_id(), Some(100));
    m.markers[0].id = 12;
    let e = m.validate().expect_err("clash");
    assert!(
        e.field == "boards[0].layout[2]" && e.message.contains("markers[0]"),
        "{e}"
    );
    m.markers[0].id = 1;
    m.markers[0].pivot_rms = Some(-0.001);
    let e = m.validate().expect_err("negative residual");
    assert_eq!(e.field, "markers[0].pivot_rms", "{e}");
    m.markers[0].pivot_rms = Some(0.001);
    assert_eq!(m.pivot_rms(), 0.001);
    let mut skew = board.clone();
    skew.layout = BoardLayout::Markers(vec![rpar_core::board::BoardMarker {
        id: 3,
        corners: [
            [0.0, 0.0, 0.0],
            [0.05, 0.0, 0.0],
            [0.05, 0.04, 0.0],
            [0.0, 0.04, 0.0],
        ],
    }]);
    let e = skew.geometry("boards[0]").expect_err("not square");
    assert!(
        e.field == "boards[0].layout[0]" && e.message.contains("square"),
        "{e}"
    );

    let g = board.geometry("b").expect("geometry");
    let camera_t_base = pose::from_xyz_rpy([0.05, -0.02, 0.6], [2.9, 0.2, 0.4]);
    let camera_t_board = camera_t_base * g.origin.inverse();
    let base_t_probe = pose::from_xyz_rpy([0.1, 0.05, 0.2], [0.3, 0.1, -0.5]);
    let mut tracker = Tracker::new(m, TrackSettings::default());
    let frame = tracker.update(
        &BTreeMap::from([(100, camera_t_board), (1, camera_t_base * base_t_probe)]),
        0.0,
    );
    assert!(!frame.base_frozen);
    let probe = frame.markers.iter().find(|t| t.id == 1).expect("probe");
    let (dt, dr) = pose::distance(&probe.base_t_marker.expect("in B"), &base_t_probe);
    assert!(dt < 1e-12 && dr < 1e-12);
    // B's z axis is out of the board's face: towards the camera, which looks along +z.
    assert!((camera_t_base.rotation * Vector3::z()).z < 0.0);
    let tip = frame.probe_tip.expect("tip");
    let want = base_t_probe * nalgebra::Point3::new(0.0, 0.0, -0.12);
    assert!((tip - want.coords).norm() < 1e-12);
    let frame = tracker.update(&BTreeMap::new(), 0.1);
    assert!(frame.base_frozen, "without the board the world is frozen");
}

/// The tip covariance that two corner fits imply, against dense sampling: corners perturbed by
/// the noise their residual implies, each pose refitted by Gauss–Newton, the tip carried to B;
/// the sampled covariance's trace within 15 % of the first-order one.
#[test]
fn the_fits_tip_covariance_matches_refitting_noisy_corners() {
    use nalgebra::{DMatrix, DVector, Matrix3};
    use rpar_core::tracking::{PoseFit, tip_covariance};
    let (fx, fy) = (600.0, 600.0);
    let square = |s: f64| -> Vec<Vector3<f64>> {
        let h = s / 2.0;
        [(-h, h), (h, h), (h, -h), (-h, -h)]
            .iter()
            .map(|(x, y)| Vector3::new(*x, *y, 0.0))
            .collect()
    };
    let project = |p: &Pose, o: &[Vector3<f64>]| -> Vec<f64> {
        o.iter()
            .flat_map(|v| {
                let x = p * nalgebra::Point3::from(*v);
                [fx * x.x / x.z, fy * x.y / x.z]
            })
            .collect()
    };
    let nudge = |p: &Pose, d: &[f64]| {
        Pose::from_parts(
            (p.translation.vector + Vector3::new(d[3], d[4], d[5])).into(),
            UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2])) * p.rotation,
        )
    };
    // Gauss–Newton from the true pose to the noisy corners.
    let refit = |start: &Pose, o: &[Vector3<f64>], seen: &[f64]| {
        let mut p = *start;
        for _ in 0..8 {
            let r0 = DVector::from_vec(project(&p, o)) - DVector::from_row_slice(seen);
            let mut j = DMatrix::zeros(r0.len(), 6);
            for c in 0..6 {
                let mut d = [0.0; 6];
                d[c] = 1e-7;
                let rc =
                    DVector::from_vec(project(&nudge(&p, &d), o)) - DVector::from_row_slice(seen);
                j.set_column(c, &((rc - &r0) / 1e-7));
            }
            let step = (j.transpose() * &j)
                .lu()
                .solve(&(-(j.transpose() * r0)))
                .expect("solve");
            p = nudge(&p, step.as_slice());
        }
        p
    };
    let camera_t_base = pose::from_xyz_rpy([0.05, -0.1, 0.9], [2.7, 0.2, 0.3]);
    let camera_t_probe = camera_t_base * pose::from_xyz_rpy([0.3, 0.1, 0.25], [0.2, -0.1, 0.6]);
    let (ob, op) = (square(0.1), square(0.05));
    let tip = Vector3::new(0.0, 0.0, -0.1);
    let reproj = 0.2;
    let fit = |p: Pose, o: &[Vector3<f64>]| PoseFit {
        camera_t_marker: p,
        object: o.to_vec(),
        reproj_px: reproj,
    };
    let cov = tip_covariance(
        &fit(camera_t_base, &ob),
        &fit(camera_t_probe, &op),
        &Pose::identity(),
        &tip,
        fx,
        fy,
    )
    .expect("covariance");
    // Four corners, six parameters, rms per coordinate: σ² = 8·rms²/2.
    let sigma = reproj * 2.0;
    let mut rng = SplitMix64::new(11);
    let (cb, cp) = (project(&camera_t_base, &ob), project(&camera_t_probe, &op));
    let truth = (camera_t_base.inverse() * camera_t_probe * nalgebra::Point3::from(tip)).coords;
    let mut sampled = Matrix3::zeros();
    let n = 2000;
    for _ in 0..n {
        let noisy = |c: &[f64], rng: &mut SplitMix64| -> Vec<f64> {
            c.iter().map(|v| v + sigma * rng.normal()).collect()
        };
        let b = refit(&camera_t_base, &ob, &noisy(&cb, &mut rng));
        let p = refit(&camera_t_probe, &op, &noisy(&cp, &mut rng));
        let d = (b.inverse() * p * nalgebra::Point3::from(tip)).coords - truth;
        sampled += d * d.transpose() / n as f64;
    }
    let (a, s) = (cov.trace(), sampled.trace());
    assert!(
        (a - s).abs() < 0.15 * s,
        "first order {a:e} m², sampled {s:e} m²"
    );
}
