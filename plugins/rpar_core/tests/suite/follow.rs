//! Following a curve against independent truth: frames orthonormal, right-handed and
//! twist-free (constant normal for a planar curve), the tool tip on the curve at every sample,
//! the path inside the CFV at dense resampling, and the roll search finding the side the CFV
//! was painted on.

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use rpar_core::RobotModel;
use rpar_core::cfv::{Cfv, ContainSettings, Sphere};
use rpar_core::follow::{
    FollowError, FollowSettings, default_curve_t_tool, follow, rotation_minimising_frames,
    start_frame, tangents,
};
use rpar_core::job::JobControl;
use rpar_core::validity::{CheckSettings, Validator};

fn seam(n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64;
            Vector3::new(
                0.5 + 0.05 * (PI * u).sin(),
                -0.2 + 0.4 * u,
                0.1 + 0.04 * (2.0 * PI * u).sin(),
            )
        })
        .collect()
}

#[test]
fn frames_are_orthonormal_right_handed_and_twist_free() {
    // A planar curve: the rotation-minimising frame keeps the plane normal fixed.
    let pts: Vec<Vector3<f64>> = (0..400)
        .map(|i| {
            let u = i as f64 / 399.0 * 3.0;
            Vector3::new(0.3 * u.cos(), 0.2 * (1.3 * u).sin(), 0.0)
        })
        .collect();
    let tan = tangents(&pts);
    let first = start_frame(
        &pts[0],
        &tan[0],
        &(pts[0]
            + Vector3::new(0.0, 0.0, 0.0)
            + Vector3::new(1.0, 0.0, 0.0) * 0.0
            + Vector3::new(0.1, 0.05, 0.0)),
    )
    .expect("frame");
    let frames = rotation_minimising_frames(&pts, &tan, &first);
    for (f, t) in frames.iter().zip(&tan) {
        assert!(
            (f.transpose() * f - nalgebra::Matrix3::identity())
                .abs()
                .max()
                < 1e-12,
            "orthonormal"
        );
        assert!((f.determinant() - 1.0).abs() < 1e-12, "right-handed");
        assert!((f.column(1) - t).norm() < 1e-12, "Y is the tangent");
        assert!(
            (f.column(2).into_owned() - first.column(2).into_owned()).norm() < 1e-9,
            "no twist about a planar curve"
        );
    }
    // A 3D curve: X does not turn about the tangent, (X_{i+1} − X_i)·Z_i = O(h²).
    let pts = seam(2000);
    let tan = tangents(&pts);
    let first = start_frame(&pts[0], &tan[0], &(pts[0] + Vector3::z())).expect("frame");
    let frames = rotation_minimising_frames(&pts, &tan, &first);
    for w in frames.windows(2) {
        let dx = w[1].column(0) - w[0].column(0);
        assert!(
            dx.dot(&w[0].column(2)).abs() < 1e-6,
            "twist {}",
            dx.dot(&w[0].column(2))
        );
    }
    // The start frame: X is the probe tip's projection on the normal plane, Z = X × Y.
    let f = frames[0];
    let d = Vector3::z() - tan[0] * Vector3::z().dot(&tan[0]);
    assert!((f.column(0) - d.normalize()).norm() < 1e-12);
    assert!((f.column(2) - f.column(0).cross(&f.column(1))).norm() < 1e-12);
    assert!(
        start_frame(&pts[0], &tan[0], &(pts[0] + tan[0] * 0.1)).is_none(),
        "a tip on the tangent gives no X"
    );
}

/// A CFV painted along the side `dir(p, frame X, frame Z)` of each seam point.
fn painted(
    pts: &[Vector3<f64>],
    side: impl Fn(&nalgebra::Matrix3<f64>) -> Vector3<f64>,
    probe: Vector3<f64>,
) -> Cfv {
    let tan = tangents(pts);
    let first = start_frame(&pts[0], &tan[0], &probe).expect("frame");
    let frames = rotation_minimising_frames(pts, &tan, &first);
    let mut spheres = Vec::new();
    for (p, f) in pts.iter().zip(&frames).step_by(4) {
        for d in [0.04, 0.09, 0.14] {
            spheres.push(Sphere {
                center: p + side(f) * d,
                radius: 0.085,
                stroke: 0,
            });
        }
    }
    Cfv::from_spheres(spheres)
}

#[test]
fn the_follow_path_keeps_the_tool_on_the_curve_and_inside_the_cfv() {
    let robot = RobotModel::load("puma560").expect("puma");
    let pts = seam(120);
    let probe = pts[0] + Vector3::new(-0.15, 0.0, 0.25);
    let cfv = painted(&pts, |f| f.column(0).into_owned(), probe);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let tool = default_curve_t_tool(&robot);
    let out = follow(
        &v,
        &pts,
        &probe,
        &tool,
        &FollowSettings::default(),
        &JobControl::none(),
    )
    .expect("follows");
    assert_eq!(out.roll, 0.0);
    assert_eq!(out.q.len(), pts.len());
    let ee = &robot.end_effector;
    for (i, q) in out.q.iter().enumerate() {
        // The far end of the end-effector cylinder is on the curve.
        let tip = robot.end_effector_pose(q) * Point3::new(0.0, 0.0, ee.length);
        assert!(
            (tip.coords - pts[i]).norm() < 1e-9,
            "sample {i}: tip {:?} vs {:?}",
            tip,
            pts[i]
        );
        if i > 0 {
            assert!(out.t[i] > out.t[i - 1]);
            for k in 0..=20 {
                let qq = out.q[i - 1] + (q - out.q[i - 1]) * (k as f64 / 20.0);
                let c = cfv.contains_cylinder(
                    &robot.end_effector_pose(&qq),
                    ee.radius,
                    ee.length,
                    &ContainSettings::default(),
                );
                assert!(c.inside, "between samples {} and {i}", i - 1);
            }
            assert!((q - out.q[i - 1]).amax() <= 0.3 + 1e-12, "continuous");
        }
    }
}

#[test]
fn the_roll_search_finds_the_side_the_cfv_was_painted_on() {
    let robot = RobotModel::load("puma560").expect("puma");
    let pts = seam(80);
    let probe = pts[0] + Vector3::new(-0.15, 0.0, 0.25);
    // Painted along the frame's X axis rolled by −50° about Y (X' = X cos φ − Z sin φ).
    let phi = -50f64.to_radians();
    let cfv = painted(
        &pts,
        |f| (f.column(0) * phi.cos() - f.column(2) * phi.sin()).into_owned(),
        probe,
    );
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let out = follow(
        &v,
        &pts,
        &probe,
        &default_curve_t_tool(&robot),
        &FollowSettings::default(),
        &JobControl::none(),
    )
    .expect("some roll works");
    assert!(
        (out.roll - phi).abs() <= 30f64.to_radians() + 1e-9,
        "roll {}°",
        out.roll.to_degrees()
    );
    let first = &out.attempts[0];
    assert_eq!(first.roll, 0.0);
    assert!(first.failure.is_some(), "roll 0 fails and says where");
}

#[test]
fn an_unreachable_curve_fails_with_every_roll_reported() {
    let robot = RobotModel::load("puma560").expect("puma");
    let pts: Vec<Vector3<f64>> = seam(30)
        .iter()
        .map(|p| p + Vector3::new(2.0, 0.0, 0.0))
        .collect();
    let probe = pts[0] + Vector3::z();
    let cfv = painted(&pts, |f| f.column(0).into_owned(), probe);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    match follow(
        &v,
        &pts,
        &probe,
        &default_curve_t_tool(&robot),
        &FollowSettings::default(),
        &JobControl::none(),
    ) {
        Err(FollowError::NoRoll { attempts }) => {
            assert_eq!(attempts.len(), 36);
            let f = attempts[0].failure.as_ref().expect("failure");
            assert_eq!(f.index, 0);
            assert!(matches!(
                f.reason,
                rpar_core::follow::FollowFailReason::Unreachable { .. }
            ));
        }
        other => panic!("expected NoRoll, got {other:?}"),
    }
}

/// The largest share of its speed limit any joint reaches between samples, and which joint.
fn peak_speed_share(robot: &RobotModel, q: &[rpar_core::Joints], t: &[f64]) -> (f64, usize) {
    let vmax = robot.vmax();
    let mut peak = (0.0, 0);
    for i in 1..q.len() {
        for j in 0..robot.dof() {
            let share = (q[i][j] - q[i - 1][j]).abs() / (t[i] - t[i - 1]) / vmax[j];
            if share > peak.0 {
                peak = (share, j);
            }
        }
    }
    peak
}

/// The Panda's seven joints all keep their speed limits along a followed seam: with its
/// seventh joint's limit cut to a tenth of what the seam asks of it, the timing stretches and
/// the seventh joint is the one at its limit, at it and not over.
#[test]
fn following_with_seven_joints_keeps_the_seventh_within_its_speed_limit() {
    let robot = RobotModel::load("panda").expect("panda");
    let pts: Vec<Vector3<f64>> = seam(80)
        .iter()
        .map(|p| Vector3::new(p.x, p.y, p.z + 0.3))
        .collect();
    let probe = pts[0] + Vector3::new(-0.15, 0.0, 0.25);
    let cfv = Cfv::from_spheres(vec![Sphere {
        center: Vector3::new(0.3, 0.0, 0.4),
        radius: 1.2,
        stroke: 0,
    }]);
    let tool = default_curve_t_tool(&robot);
    let run = |r: &RobotModel| {
        let v = Validator::new(r, &cfv, &[], CheckSettings::default());
        follow(
            &v,
            &pts,
            &probe,
            &tool,
            &FollowSettings::default(),
            &JobControl::none(),
        )
        .expect("the Panda follows the seam")
    };
    let free = run(&robot);
    assert_eq!(free.q[0].len(), 7);
    let (share, _) = peak_speed_share(&robot, &free.q, &free.t);
    assert!(share <= 1.0 + 1e-9, "a joint at {share} of its limit");
    // The seventh joint's fastest move at the tool speed alone, and a limit a tenth of it.
    let asked = (1..free.q.len())
        .map(|i| (free.q[i][6] - free.q[i - 1][6]).abs() / (free.t[i] - free.t[i - 1]))
        .fold(0.0, f64::max);
    assert!(asked > 0.0, "the seam turns the seventh joint");
    let mut slow = robot.clone();
    slow.links[6].vmax = asked / 10.0;
    let out = run(&slow);
    let (share, joint) = peak_speed_share(&slow, &out.q, &out.t);
    assert_eq!(joint, 6, "the seventh joint sets the pace");
    assert!((share - 1.0).abs() < 1e-9, "at its limit: {share}");
    let (d_free, d_slow) = (free.t[free.t.len() - 1], out.t[out.t.len() - 1]);
    assert!(d_slow > 1.5 * d_free, "{d_slow} s against {d_free} s");
}
