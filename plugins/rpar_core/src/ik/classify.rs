//! Classifying a robot's geometry for the closed-form solvers: the DH chain of a six-joint arm
//! is extracted from its joint axes (lines in space at `q = 0`) with tolerances, and checked for
//! a spherical wrist or three parallel axes.
//!
//! Extraction follows the DH construction: `z_{i−1}` is joint `i`'s axis, `x_i` the common normal
//! from axis `i` to axis `i + 1` (through the previous origin when they are parallel), and the
//! joint's direction sign is chosen so that parallel consecutive axes point the same way.

use nalgebra::Vector3;

use crate::kinematics::LinkFrame;
use crate::pose::Pose;
use crate::robot::{Dh, DhChain, JointKind, RobotModel, Solver};

/// Axes closer than this to parallel (sine of the angle), or lines closer than this (m), are
/// taken as parallel or intersecting. URDFs write `rpy` to 9 digits and carry offsets of 1e-11 m.
pub const GEOMETRY_TOL: f64 = 1e-6;

/// The closed-form solver a DH chain fits, if any.
pub fn classify_dh(chain: &DhChain) -> Option<Solver> {
    if super::opw::fits(chain) {
        Some(Solver::SphericalWrist(*chain))
    } else if super::ur::fits(chain) {
        Some(Solver::ThreeParallel(*chain))
    } else {
        None
    }
}

/// The solver for a robot of the general chain: closed form when its axes allow, numerical
/// otherwise.
pub fn classify(robot: &RobotModel) -> Solver {
    if robot.dof() == 7 {
        return Solver::Redundant {
            swept: redundant_joint(robot),
        };
    }
    if robot.dof() != 6 || robot.links.iter().any(|l| l.kind != JointKind::Revolute) {
        return Solver::Numerical;
    }
    let Some(chain) = extract_dh(robot) else {
        return Solver::Numerical;
    };
    match classify_dh(&chain) {
        Some(solver) if agrees(robot, &chain) => solver,
        _ => Solver::Numerical,
    }
}

/// The joint swept across the redundancy of a 7-joint arm: the third, the upper-arm roll of the
/// Panda and the iiwa.
fn redundant_joint(_robot: &RobotModel) -> usize {
    2
}

/// Whether the extracted chain reproduces the robot's forward kinematics at test
/// configurations (a guard against a wrong extraction).
fn agrees(robot: &RobotModel, chain: &DhChain) -> bool {
    let mut rng = crate::rng::SplitMix64::new(7);
    (0..8).all(|_| {
        let q = crate::robot::Joints::from_fn(6, |i| {
            let (lo, hi) = robot.links[i].limits;
            rng.range(lo.max(-3.0), hi.min(3.0))
        });
        let mut t = LinkFrame::from_pose(&chain.base_t_0);
        for (d, &qi) in chain.dh.iter().zip(q.iter()) {
            t = t.compose(&crate::kinematics::dh_frame(d, qi));
        }
        let t = t.compose(&LinkFrame::from_pose(&chain.t6_t_flange));
        let f = robot.chain(&(q));
        let truth = robot.flange_frame(&f);
        let base = LinkFrame::from_pose(&robot.mount).inverse().compose(&truth);
        (base.p - t.p).norm() < 1e-5 && (base.r - t.r).norm() < 1e-5
    })
}

/// Snaps a value to `0` and an angle to a multiple of 90° when within tolerance.
fn snap(x: f64) -> f64 {
    if x.abs() < GEOMETRY_TOL { 0.0 } else { x }
}

fn snap_angle(a: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    let k = (a / q).round();
    if (a - k * q).abs() < GEOMETRY_TOL {
        let v = k * q;
        // Keep the angle in (−π, π].
        if v <= -std::f64::consts::PI + 1e-12 {
            std::f64::consts::PI
        } else {
            v
        }
    } else {
        a
    }
}

fn signed_angle(from: &Vector3<f64>, to: &Vector3<f64>, about: &Vector3<f64>) -> f64 {
    from.cross(to).dot(about).atan2(from.dot(to))
}

/// Any unit vector perpendicular to `z`, preferring `hint` projected.
fn perpendicular(z: &Vector3<f64>, hint: &Vector3<f64>) -> Vector3<f64> {
    let h = hint - z * z.dot(hint);
    if h.norm() > 1e-3 {
        return h.normalize();
    }
    let other = if z.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    (other - z * z.dot(&other)).normalize()
}

/// The DH chain of a six-joint revolute robot, from its joint axes at `q = 0` in the base frame.
pub fn extract_dh(robot: &RobotModel) -> Option<DhChain> {
    let q0 = robot.zeros();
    let f = robot.chain(&q0);
    let to_base = LinkFrame::from_pose(&robot.mount).inverse();
    // Axis lines in the robot's base frame.
    let axes: Vec<(Vector3<f64>, Vector3<f64>)> = (0..6)
        .map(|j| {
            let (o, u) = robot.joint_axis(&f, j);
            (to_base.point(&o), to_base.r * u)
        })
        .collect();
    let flange = to_base.compose(&robot.flange_frame(&f));

    // Frame 0: z on axis 1, origin at the foot of the base origin on it, x from the base x.
    let (p1, u1) = axes[0];
    let z0 = u1;
    let o0 = p1 + z0 * (-p1).dot(&z0);
    let x0 = perpendicular(&z0, &Vector3::x());
    let mut frame = (o0, x0, z0);
    let base_t_0 = frame_pose(&frame);
    let mut dh = [Dh {
        d: 0.0,
        a: 0.0,
        alpha: 0.0,
        offset: 0.0,
        sign: 1.0,
    }; 6];
    dh[0].sign = 1.0;
    for i in 0..6 {
        let (o_prev, x_prev, z_prev) = frame;
        // The next axis: joint i + 2's, or for frame 6 the last axis through the flange.
        let (p_next, mut z_next, sign_next) = if i < 5 {
            let (p, u) = axes[i + 1];
            let s = if u.cross(&z_prev).norm() < GEOMETRY_TOL && u.dot(&z_prev) < 0.0 {
                -1.0
            } else {
                1.0
            };
            (p, u * s, s)
        } else {
            // Frame 6: z along axis 6, origin at the flange's foot on it.
            (flange.p, z_prev, 1.0)
        };
        z_next = z_next.normalize();
        let (c_prev, c_next, x_i);
        let cross = z_prev.cross(&z_next);
        if cross.norm() > GEOMETRY_TOL {
            // Skew or intersecting: the common normal between the lines.
            let w = o_prev - p_next;
            let b = z_prev.dot(&z_next);
            let (d1, d2) = (z_prev.dot(&w), z_next.dot(&w));
            let den = 1.0 - b * b;
            let s = (b * d2 - d1) / den;
            let t = (d2 - b * d1) / den;
            c_prev = o_prev + z_prev * s;
            c_next = p_next + z_next * t;
            let gap = c_next - c_prev;
            x_i = if gap.norm() > GEOMETRY_TOL {
                gap.normalize()
            } else {
                cross.normalize()
            };
        } else {
            // Parallel (or the last frame): the normal through the previous origin.
            c_prev = o_prev;
            let foot = p_next + z_next * (o_prev - p_next).dot(&z_next);
            c_next = foot;
            let gap = c_next - c_prev;
            x_i = if gap.norm() > GEOMETRY_TOL {
                gap.normalize()
            } else {
                x_prev
            };
        }
        let d = (c_prev - o_prev).dot(&z_prev);
        let a = (c_next - c_prev).dot(&x_i);
        let alpha = signed_angle(&z_prev, &z_next, &x_i);
        let offset = signed_angle(&x_prev, &x_i, &z_prev);
        dh[i].d = snap(d);
        dh[i].a = snap(a);
        dh[i].alpha = snap_angle(alpha);
        dh[i].offset = offset;
        if i < 5 {
            dh[i + 1].sign = sign_next;
        }
        frame = (c_next, x_i, z_next);
    }
    let t06 = frame_pose(&frame);
    Some(DhChain {
        base_t_0,
        dh,
        t6_t_flange: t06.inverse() * flange.to_pose(),
        exact: false,
    })
}

fn frame_pose(f: &(Vector3<f64>, Vector3<f64>, Vector3<f64>)) -> Pose {
    let (o, x, z) = f;
    let y = z.cross(x);
    let r = nalgebra::Matrix3::from_columns(&[*x, y, *z]);
    LinkFrame { r, p: *o }.to_pose()
}
