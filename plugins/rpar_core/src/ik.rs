//! Analytic inverse kinematics for 6R arms with a spherical wrist (PUMA 560, ABB IRB 120, KUKA
//! KR 6 and their kin): all up to 8 solutions, filtered by the joint limits, ordered by distance
//! to a seed, with out-of-reach poses and singular configurations reported as such.
//!
//! The chain must have `α2 = 0`, `|α1| = |α3| = |α4| = |α5| = 90°` and `a4 = a5 = d5 = 0`
//! (checked by [`check_ik_structure`]); `d2 + d3` is the shoulder offset and any `a1`, `a3`,
//! `a6`, `d6`, `α6` and tool transform are allowed.
//!
//! Derivation (standard DH). The wrist centre `p` is the origin of frames 4 and 5 and depends on
//! `θ1..θ3` only. With `D = d2 + d3` and `r` the signed horizontal reach,
//! `p = Rz(θ1)·(r, −s1·D, ·)`, so `r = ±√(px² + py² − D²)` (shoulder branch) and
//! `θ1 = atan2(py, px) − atan2(−s1·D, r)`. In the arm plane `(X, Y) = (r − a1, s1·(pz − d1))` the
//! elbow is a 2-link problem with links `a2` and `L = √(a3² + d4²)`:
//! `cos(θ3 − ψ) = (X² + Y² − a2² − L²) / (2·a2·L)` with `ψ = atan2(s3·d4, a3)` (elbow branch), and
//! `θ2 = atan2(Y, X) − atan2(B, A)` with `A = a2 + a3·c3 + s3·d4·s3`, `B = a3·s3 − s3·d4·c3`. The wrist
//! rotation `M = R03ᵀ·R06·Rx(α6)ᵀ = Rz(θ4)Rx(α4)Rz(θ5)Rx(α5)Rz(θ6)` has third column
//! `s5·(sin θ5 cos θ4, sin θ5 sin θ4, −s4·cos θ5)`, which gives `θ5` (wrist branch) and `θ4`; `θ6`
//! follows from the remaining rotation. `s1, s3, s4, s5` are the signs of `sin α`.

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::kinematics::{LinkFrame, alpha_sin_cos};
use crate::pose::Pose;
use crate::robot::{DOF, Joints, RobotModel};

/// Tolerance (in sine of an angle, or metres) below which a configuration is reported as
/// near-singular.
pub const SINGULAR_TOL: f64 = 1e-3;

/// Which of the up to 8 closed-form branches a solution is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct IkBranch {
    /// Wrist centre in front of the first axis (`r ≥ 0`) or behind it.
    pub shoulder: Shoulder,
    /// Elbow above or below the line from shoulder to wrist centre.
    pub elbow: Elbow,
    /// Sign of `sin θ5`.
    pub wrist: Wrist,
}

/// Shoulder branch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shoulder {
    /// Wrist centre in front of the first axis.
    Front,
    /// Wrist centre behind the first axis (reaching over the shoulder).
    Back,
}

/// Elbow branch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Elbow {
    /// Elbow above the shoulder–wrist line.
    Up,
    /// Elbow below it.
    Down,
}

/// Wrist branch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wrist {
    /// `sin θ5 ≥ 0`.
    Positive,
    /// `sin θ5 < 0`.
    Negative,
}

/// Singular configurations near which a solution lies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Singularity {
    /// Wrist centre on (or near) the first joint axis' offset cylinder: `θ1` is ill-defined.
    pub shoulder: bool,
    /// Arm fully stretched or folded: the elbow branches merge.
    pub elbow: bool,
    /// Axes 4 and 6 aligned (`sin θ5 ≈ 0`): only `θ4 + θ6` is defined; `θ4` is kept at the seed.
    pub wrist: bool,
}

impl Singularity {
    /// Whether any singularity is flagged.
    pub fn any(&self) -> bool {
        self.shoulder || self.elbow || self.wrist
    }
}

/// One inverse-kinematics solution.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IkSolution {
    /// Joint angles (rad), inside the limits, each wrapped to the equivalent nearest the seed.
    pub q: Joints,
    /// The closed-form branch.
    pub branch: IkBranch,
    /// Near-singular flags.
    pub singular: Singularity,
    /// Euclidean joint distance to the seed (rad).
    pub distance_to_seed: f64,
}

/// Why a pose has no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// The wrist centre cannot be reached by the arm.
    #[error("pose out of reach: {reason} (short by {shortfall:.4} m)")]
    OutOfReach {
        /// Which constraint fails.
        reason: &'static str,
        /// How far the wrist centre is from the nearest reachable position (m).
        shortfall: f64,
    },
    /// Closed-form solutions exist, but every one is past a joint limit.
    #[error(
        "pose reachable only past the joint limits: {candidates} solutions, each with a joint outside (joint {worst_joint} by {worst_excess_deg:.2}° at best)"
    )]
    JointLimits {
        /// Number of closed-form solutions found.
        candidates: usize,
        /// The joint (1-based) of the least-violating solution's largest violation.
        worst_joint: usize,
        /// That violation in degrees.
        worst_excess_deg: f64,
    },
    /// The robot does not have the structure this solver handles.
    #[error("no analytic IK for this robot: {0}")]
    Structure(StructureError),
    /// The target contains NaN or infinity.
    #[error("the target pose is not finite")]
    NotFinite,
}

/// A robot outside the structure the closed-form solver handles: the field and what it must be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} must be {expected}")]
pub struct StructureError {
    /// The robot file's field, such as `joints[1].alpha_deg`.
    pub field: String,
    /// What it must be for the solver.
    pub expected: &'static str,
}

/// Checks that a robot has the spherical-wrist structure handled by [`RobotModel::ik`].
pub fn check_ik_structure(robot: &RobotModel) -> Result<(), StructureError> {
    let l = &robot.links;
    let right = |x: f64| (x.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9;
    let err = |field: String, expected| Err(StructureError { field, expected });
    if l[1].dh.alpha.abs() > 1e-9 {
        return err(
            "joints[1].alpha_deg".into(),
            "0 (parallel shoulder and elbow axes)",
        );
    }
    for i in [0, 2, 3, 4] {
        if !right(l[i].dh.alpha) {
            return err(format!("joints[{i}].alpha_deg"), "±90");
        }
    }
    if l[3].dh.a.abs() > 1e-12 || l[4].dh.a.abs() > 1e-12 || l[4].dh.d.abs() > 1e-12 {
        return err(
            "joints[3].a, joints[4].a and joints[4].d".into(),
            "0 (spherical wrist)",
        );
    }
    if l[1].dh.a.abs() < 1e-9 || (l[2].dh.a.hypot(l[3].dh.d)) < 1e-9 {
        return err(
            "joints[1].a and the forearm (joints[2].a, joints[3].d)".into(),
            "non-zero",
        );
    }
    Ok(())
}

/// `Rz(θ)` from its cosine and sine.
fn rz_cs(c: f64, s: f64) -> Matrix3<f64> {
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `Rx(±90°)`.
fn rx_sign(sign: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -sign, 0.0, sign, 0.0)
}

fn sgn(x: f64) -> f64 {
    if x >= 0.0 { 1.0 } else { -1.0 }
}

/// `θ` wrapped to `(−π, π]`.
fn wrap_pi(t: f64) -> f64 {
    let pi = std::f64::consts::PI;
    if t > pi {
        t - std::f64::consts::TAU
    } else if t <= -pi {
        t + std::f64::consts::TAU
    } else {
        t
    }
}

/// `⌊x⌋` for the small joint-turn counts used here, without a libm call (baseline x86-64 has no
/// rounding instruction).
fn floor_fast(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// Chooses `θ + 2πk` inside `[lo, hi]` nearest to `seed`, if any.
fn wrap_into(theta: f64, lo: f64, hi: f64, seed: f64) -> Option<f64> {
    let tau = std::f64::consts::TAU;
    const SLACK: f64 = 1e-12;
    const INV_TAU: f64 = 1.0 / std::f64::consts::TAU;
    let inside = |v: f64| v >= lo - SLACK && v <= hi + SLACK;
    if hi - lo < tau {
        // Narrower than a turn: at most one equivalent is inside, and it is within a turn.
        for v in [theta, theta - tau, theta + tau] {
            if inside(v) {
                return Some(v.clamp(lo, hi));
            }
        }
    } else {
        // At least a turn wide: the equivalent nearest the seed, moved one turn inwards if past a
        // limit, is the nearest inside.
        let mut v = theta + floor_fast((seed - theta) * INV_TAU + 0.5) * tau;
        if v > hi + SLACK {
            v -= tau;
        } else if v < lo - SLACK {
            v += tau;
        }
        if inside(v) {
            return Some(v.clamp(lo, hi));
        }
    }
    let kmin = -floor_fast((theta - lo + SLACK) * INV_TAU);
    let kmax = floor_fast((hi + SLACK - theta) * INV_TAU);
    if kmin > kmax {
        return None;
    }
    let k = floor_fast((seed - theta) * INV_TAU + 0.5).clamp(kmin, kmax);
    Some((theta + k * tau).clamp(lo, hi))
}

/// The smallest limit excess of `θ + 2πk` for each joint (rad), for reporting.
fn limit_excess(theta: f64, lo: f64, hi: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let mid = 0.5 * (lo + hi);
    let v = theta + ((mid - theta) / tau).round() * tau;
    (lo - v).max(v - hi).max(0.0)
}

impl RobotModel {
    /// All inverse-kinematics solutions for `world_T_tool`, inside the joint limits and ordered by
    /// distance to `seed`.
    pub fn ik(&self, world_t_tool: &Pose, seed: &Joints) -> Result<Vec<IkSolution>, IkError> {
        let raw = self.ik_unlimited(world_t_tool, seed)?;
        let mut out = Vec::with_capacity(raw.len());
        let mut least_bad: Option<(usize, f64)> = None;
        for (theta, branch, singular) in &raw {
            let mut q = Joints::zeros();
            let mut ok = true;
            let mut worst = (0usize, 0.0f64);
            for i in 0..DOF {
                let (lo, hi) = self.links[i].limits;
                match wrap_into(theta[i], lo, hi, seed[i]) {
                    Some(v) => q[i] = v,
                    None => {
                        ok = false;
                        let e = limit_excess(theta[i], lo, hi);
                        if e > worst.1 {
                            worst = (i, e);
                        }
                    }
                }
            }
            if ok {
                out.push(IkSolution {
                    q,
                    branch: *branch,
                    singular: *singular,
                    distance_to_seed: (q - seed).norm(),
                });
            } else if least_bad.is_none_or(|(_, e)| worst.1 < e) {
                least_bad = Some(worst);
            }
        }
        if out.is_empty() {
            let (j, e) = least_bad.unwrap_or((0, 0.0));
            return Err(IkError::JointLimits {
                candidates: raw.len(),
                worst_joint: j + 1,
                worst_excess_deg: e.to_degrees(),
            });
        }
        out.sort_by(|a, b| a.distance_to_seed.total_cmp(&b.distance_to_seed));
        Ok(out)
    }

    /// The solution nearest to `seed`, if any.
    pub fn ik_nearest(&self, world_t_tool: &Pose, seed: &Joints) -> Result<IkSolution, IkError> {
        let mut s = self.ik(world_t_tool, seed)?;
        Ok(s.swap_remove(0))
    }

    /// All closed-form solutions as joint values `q` (not wrapped, not limit-checked), with
    /// their branches and singular flags.
    pub fn ik_unlimited(
        &self,
        world_t_tool: &Pose,
        seed: &Joints,
    ) -> Result<Vec<(Joints, IkBranch, Singularity)>, IkError> {
        check_ik_structure(self).map_err(IkError::Structure)?;
        let t06 =
            LinkFrame::from_pose(&(self.mount.inverse() * world_t_tool * self.tool.inverse()));
        if t06.r.iter().chain(t06.p.iter()).any(|v| !v.is_finite()) {
            return Err(IkError::NotFinite);
        }
        let l = &self.links;
        let (d1, a1) = (l[0].dh.d, l[0].dh.a);
        let a2 = l[1].dh.a;
        let a3 = l[2].dh.a;
        let d4 = l[3].dh.d;
        let big_d = l[1].dh.d + l[2].dh.d;
        let (s1, s3, s4, s5) = (
            sgn(l[0].dh.alpha),
            sgn(l[2].dh.alpha),
            sgn(l[3].dh.alpha),
            sgn(l[4].dh.alpha),
        );
        let (a6, d6) = (l[5].dh.a, l[5].dh.d);
        let (sa6, ca6) = alpha_sin_cos(l[5].dh.alpha);
        let r06 = t06.r;
        let p = t06.p + r06 * Vector3::new(-a6, -d6 * sa6, -d6 * ca6);

        let rho2 = p.x * p.x + p.y * p.y;
        let mut r2 = rho2 - big_d * big_d;
        if r2 < 0.0 {
            if r2 > -1e-10 {
                r2 = 0.0;
            } else {
                return Err(IkError::OutOfReach {
                    reason: "the wrist centre lies inside the shoulder-offset cylinder about axis 1",
                    shortfall: big_d.abs() - rho2.sqrt(),
                });
            }
        }
        let r_abs = r2.sqrt();
        let shoulder_sing = r_abs < SINGULAR_TOL;
        let big_l2 = a3 * a3 + d4 * d4;
        let big_l = big_l2.sqrt();
        // ψ = atan2(s3·d4, a3) by its cosine and sine.
        let (cpsi, spsi) = (a3 / big_l, s3 * d4 / big_l);
        let psi = spsi.atan2(cpsi);
        // M = R03ᵀ · R06 · Rx(α6)ᵀ.
        #[rustfmt::skip]
        let rx6t = Matrix3::new(1.0, 0.0, 0.0, 0.0, ca6, sa6, 0.0, -sa6, ca6);
        let m_base = r06 * rx6t;

        let mut out = Vec::with_capacity(8);
        let mut shortfall = f64::INFINITY;
        let n_shoulders = if r_abs > 0.0 { 2 } else { 1 };
        for k in 0..n_shoulders {
            let (sr, shoulder) = if k == 0 {
                (1.0, Shoulder::Front)
            } else {
                (-1.0, Shoulder::Back)
            };
            let r = sr * r_abs;
            // p_xy = Rz(θ1)·(r, −s1·D): solve for cos θ1 and sin θ1 directly.
            let n1 = r * r + big_d * big_d;
            let (c1, sn1) = if n1 > 0.0 {
                (
                    (p.x * r - p.y * s1 * big_d) / n1,
                    (p.y * r + p.x * s1 * big_d) / n1,
                )
            } else {
                let t = seed[0] + l[0].dh.offset;
                (t.cos(), t.sin())
            };
            let th1 = sn1.atan2(c1);
            let x = r - a1;
            let y = s1 * (p.z - d1);
            let w2 = x * x + y * y;
            let mut c = (w2 - a2 * a2 - big_l2) / (2.0 * a2 * big_l);
            if c.abs() > 1.0 {
                if c.abs() < 1.0 + 1e-10 {
                    c = c.signum();
                } else {
                    let w = w2.sqrt();
                    let s = if c > 0.0 {
                        w - (a2.abs() + big_l)
                    } else {
                        (a2.abs() - big_l).abs() - w
                    };
                    shortfall = shortfall.min(s);
                    continue;
                }
            }
            let sabs = (1.0 - c * c).max(0.0).sqrt();
            let elbow_sing = sabs < SINGULAR_TOL;
            let ac = c.acos();
            let n_elbows = if sabs > 0.0 { 2 } else { 1 };
            for e in [1.0, -1.0].into_iter().take(n_elbows) {
                // θ3 = ψ + e·acos(c): cosine and sine by angle addition.
                let (cd, sd) = (c, e * sabs);
                let cs3 = cpsi * cd - spsi * sd;
                let sn3 = spsi * cd + cpsi * sd;
                let th3 = wrap_pi(psi + e * ac);
                let big_a = a2 + a3 * cs3 + s3 * d4 * sn3;
                let big_b = a3 * sn3 - s3 * d4 * cs3;
                // θ2 = atan2(Y, X) − atan2(B, A); |(A, B)| = |(X, Y)|.
                let (c2, sn2) = if w2 > 0.0 {
                    ((x * big_a + y * big_b) / w2, (y * big_a - x * big_b) / w2)
                } else {
                    (1.0, 0.0)
                };
                let th2 = sn2.atan2(c2);
                // Elbow up/down: the side of the shoulder–wrist line the elbow is on, "up"
                // meaning world +z (the arm plane's +s1·Y direction).
                let side = sgn(s1 * x) * (x * sn2 - y * c2);
                let elbow = if side >= 0.0 { Elbow::Up } else { Elbow::Down };

                let (c23, s23) = (c2 * cs3 - sn2 * sn3, sn2 * cs3 + c2 * sn3);
                let r03 = rz_cs(c1, sn1) * rx_sign(s1) * rz_cs(c23, s23) * rx_sign(s3);
                let mm = r03.transpose() * m_base;
                let c5 = -s4 * s5 * mm[(2, 2)];
                let s5abs = (mm[(0, 2)] * mm[(0, 2)] + mm[(1, 2)] * mm[(1, 2)]).sqrt();
                let wrist_sing = s5abs < SINGULAR_TOL;
                let singular = Singularity {
                    shoulder: shoulder_sing,
                    elbow: elbow_sing,
                    wrist: wrist_sing,
                };
                let to_q = |th: [f64; 6]| Joints::from_fn(|i, _| th[i] - l[i].dh.offset);
                if s5abs > 1e-12 {
                    let th5 = s5abs.atan2(c5);
                    let th4 = (s5 * mm[(1, 2)]).atan2(s5 * mm[(0, 2)]);
                    // Third row of M: s4·sin θ5·(cos θ6, −sin θ6).
                    let th6 = (-s4 * mm[(2, 1)]).atan2(s4 * mm[(2, 0)]);
                    out.push((
                        to_q([th1, th2, th3, th4, th5, th6]),
                        IkBranch {
                            shoulder,
                            elbow,
                            wrist: Wrist::Positive,
                        },
                        singular,
                    ));
                    // The flipped wrist: θ4 + π, −θ5, θ6 + π.
                    let pi = std::f64::consts::PI;
                    out.push((
                        to_q([th1, th2, th3, wrap_pi(th4 + pi), -th5, wrap_pi(th6 + pi)]),
                        IkBranch {
                            shoulder,
                            elbow,
                            wrist: Wrist::Negative,
                        },
                        singular,
                    ));
                } else {
                    // Axes 4 and 6 aligned: keep θ4 at the seed, θ6 takes the rest.
                    let th5 = if c5 >= 0.0 { 0.0 } else { std::f64::consts::PI };
                    let th4 = seed[3] + l[3].dh.offset;
                    let (sn5, cs5) = (th5.sin(), th5.cos());
                    let rest =
                        (rz_cs(th4.cos(), th4.sin()) * rx_sign(s4) * rz_cs(cs5, sn5) * rx_sign(s5))
                            .transpose()
                            * mm;
                    let th6 = rest[(1, 0)].atan2(rest[(0, 0)]);
                    out.push((
                        to_q([th1, th2, th3, th4, th5, th6]),
                        IkBranch {
                            shoulder,
                            elbow,
                            wrist: Wrist::Positive,
                        },
                        singular,
                    ));
                }
            }
        }
        if out.is_empty() {
            return Err(IkError::OutOfReach {
                reason: "the wrist centre is farther than the stretched arm or nearer than the folded arm",
                shortfall,
            });
        }
        Ok(out)
    }
}
