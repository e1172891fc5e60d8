//! Inverse kinematics for every rpar arm: all solutions inside the joint limits, ordered by
//! distance to a seed, with out-of-reach poses and singular configurations reported as such.
//!
//! The loader classifies each robot's geometry from its joint axes ([`classify`]) and picks a
//! solver ([`Solver`]):
//! - spherical wrist (OPW type) — closed form, all 8 branches ([`opw`]);
//! - three parallel consecutive axes 2, 3, 4 (UR type) — closed form, all 8 branches ([`ur`]);
//! - any other six-joint arm — damped least squares from branch-diverse seeds ([`numeric`]);
//! - seven joints — the same across the redundancy, sweeping one joint, with null-space motion
//!   toward the seed for the nearest solution.
//!
//! The closed forms work on the robot's DH chain. For DH robot files it is the robot itself;
//! for URDF robots it is extracted from the joint axes with tolerances, and each solution is
//! polished by Newton steps on the true chain.
//!
//! Spherical-wrist derivation (standard DH). The wrist centre `p` is the origin of frames 4 and
//! 5 and depends on `θ1..θ3` only. With `D = d2 + d3` and `r` the signed horizontal reach,
//! `p = Rz(θ1)·(r, −s1·D, ·)`, so `r = ±√(px² + py² − D²)` (shoulder branch) and
//! `θ1 = atan2(py, px) − atan2(−s1·D, r)`. In the arm plane `(X, Y) = (r − a1, s1·(pz − d1))` the
//! elbow is a 2-link problem with links `a2` and `L = √(a3² + d4²)`:
//! `cos(θ3 − ψ) = (X² + Y² − a2² − L²) / (2·a2·L)` with `ψ = atan2(s3·d4, a3)` (elbow branch), and
//! `θ2 = atan2(Y, X) − atan2(B, A)` with `A = a2 + a3·c3 + s3·d4·s3`, `B = a3·s3 − s3·d4·c3`. The wrist
//! rotation `M = R03ᵀ·R06·Rx(α6)ᵀ = Rz(θ4)Rx(α4)Rz(θ5)Rx(α5)Rz(θ6)` has third column
//! `s5·(sin θ5 cos θ4, sin θ5 sin θ4, −s4·cos θ5)`, which gives `θ5` (wrist branch) and `θ4`; `θ6`
//! follows from the remaining rotation. `s1, s3, s4, s5` are the signs of `sin α`.

pub mod classify;
pub mod numeric;
pub mod opw;
pub mod ur;

use nalgebra::Matrix3;
use serde::Serialize;

use crate::kinematics::LinkFrame;
use crate::pose::Pose;
use crate::robot::{Joints, RobotModel, Solver};

pub use classify::classify_dh;

/// One closed-form solution as DH angles, with its branch and singular flags.
pub(crate) type Raw = ([f64; 6], IkBranch, Singularity);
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
    /// The Jacobian is near rank-deficient (smallest singular value below [`SINGULAR_TOL`]); the
    /// numerical solvers report this, as they do not name the kind of singularity.
    pub jacobian: bool,
}

impl Singularity {
    /// Whether any singularity is flagged.
    pub fn any(&self) -> bool {
        self.shoulder || self.elbow || self.wrist || self.jacobian
    }
}

/// One inverse-kinematics solution.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IkSolution {
    /// Joint angles (rad), inside the limits, each wrapped to the equivalent nearest the seed.
    pub q: Joints,
    /// The closed-form branch (`None` for the numerical solvers).
    pub branch: Option<IkBranch>,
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
    /// The numerical solver found no configuration that reaches the pose.
    #[error(
        "no joint configuration reaches the pose from {starts} starts (nearest miss {miss_m:.4} m, {miss_deg:.2}°): it is out of reach or past the joint limits"
    )]
    NotFound {
        /// How many starting configurations were tried.
        starts: usize,
        /// The smallest position error reached (m).
        miss_m: f64,
        /// The rotation error at that point (deg).
        miss_deg: f64,
    },
    /// The robot's solver is not a closed form.
    #[error("this robot has no closed-form IK (its solver is {0})")]
    NotAnalytic(&'static str),
    /// The target contains NaN or infinity.
    #[error("the target pose is not finite")]
    NotFinite,
}

/// `r² = ρ² − D²`: the squared horizontal reach of a wrist at squared distance `ρ²` from axis 1
/// past the shoulder offset `D`, zero when within rounding of the offset cylinder, and out of
/// reach (`reason`) when inside it.
pub(crate) fn reach_past_offset(
    rho2: f64,
    big_d: f64,
    reason: &'static str,
) -> Result<f64, IkError> {
    let r2 = rho2 - big_d * big_d;
    if r2 >= 0.0 {
        Ok(r2)
    } else if r2 > -1e-10 {
        Ok(0.0)
    } else {
        Err(IkError::OutOfReach {
            reason,
            shortfall: big_d.abs() - rho2.sqrt(),
        })
    }
}

/// `Rz(θ)` from its cosine and sine.
pub(crate) fn rz_cs(c: f64, s: f64) -> Matrix3<f64> {
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `Rx(±90°)`.
pub(crate) fn rx_sign(sign: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -sign, 0.0, sign, 0.0)
}

pub(crate) fn sgn(x: f64) -> f64 {
    if x >= 0.0 { 1.0 } else { -1.0 }
}

/// `θ` wrapped to `(−π, π]`.
pub(crate) fn wrap_pi(t: f64) -> f64 {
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
pub(crate) fn wrap_into(theta: f64, lo: f64, hi: f64, seed: f64) -> Option<f64> {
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
        self.ik_closed_form_or_numeric(world_t_tool, seed, false)
    }

    /// The solution nearest to `seed`, if any. For the numerical solvers this starts from the
    /// seed (following the probe) and falls back to every start only when that fails; a closed
    /// form extracted from a URDF polishes only the nearest of its solutions.
    pub fn ik_nearest(&self, world_t_tool: &Pose, seed: &Joints) -> Result<IkSolution, IkError> {
        if self.solver.dh().is_none()
            && let Some(s) = numeric::solve_nearest(self, world_t_tool, seed)
        {
            return Ok(s);
        }
        let mut s = self.ik_closed_form_or_numeric(world_t_tool, seed, true)?;
        Ok(s.swap_remove(0))
    }

    /// Every solution (or, with `nearest_only`, at least the nearest one), inside the limits
    /// and sorted by distance to the seed.
    fn ik_closed_form_or_numeric(
        &self,
        world_t_tool: &Pose,
        seed: &Joints,
        nearest_only: bool,
    ) -> Result<Vec<IkSolution>, IkError> {
        if !world_t_tool
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            || !world_t_tool.rotation.coords.iter().all(|v| v.is_finite())
        {
            return Err(IkError::NotFinite);
        }
        let Some(chain) = self.solver.dh() else {
            return numeric::solve_all(self, world_t_tool, seed);
        };
        let raw = self.ik_unlimited(world_t_tool, seed)?;
        let mut out = Vec::with_capacity(raw.len());
        let mut least_bad: Option<(usize, f64)> = None;
        for (q_raw, branch, singular) in &raw {
            let mut q = self.zeros();
            let mut ok = true;
            let mut worst = (0usize, 0.0f64);
            for i in 0..6 {
                let (lo, hi) = self.links[i].limits;
                match wrap_into(q_raw[i], lo, hi, seed[i]) {
                    Some(v) => q[i] = v,
                    None => {
                        ok = false;
                        let e = limit_excess(q_raw[i], lo, hi);
                        if e > worst.1 {
                            worst = (i, e);
                        }
                    }
                }
            }
            if ok {
                out.push(IkSolution {
                    q,
                    branch: Some(*branch),
                    singular: *singular,
                    distance_to_seed: (q - seed).norm(),
                });
            } else if least_bad.is_none_or(|(_, e)| worst.1 < e) {
                least_bad = Some(worst);
            }
        }
        out.sort_by(|a, b| a.distance_to_seed.total_cmp(&b.distance_to_seed));
        if !chain.exact {
            // The DH chain was extracted with tolerances: polish on the true chain (only until
            // one survives when the nearest is all that is wanted).
            let mut polished = Vec::with_capacity(out.len());
            for mut s in out {
                match numeric::polish(self, world_t_tool, &s.q) {
                    Some(p) if self.within_limits(&p, 1e-12) => {
                        s.distance_to_seed = (p - seed).norm();
                        s.q = p;
                        polished.push(s);
                        if nearest_only {
                            break;
                        }
                    }
                    _ => least_bad = least_bad.or(Some((0, 0.0))),
                }
            }
            polished.sort_by(|a, b| a.distance_to_seed.total_cmp(&b.distance_to_seed));
            out = polished;
        }
        if out.is_empty() {
            let (j, e) = least_bad.unwrap_or((0, 0.0));
            return Err(IkError::JointLimits {
                candidates: raw.len(),
                worst_joint: j + 1,
                worst_excess_deg: e.to_degrees(),
            });
        }
        Ok(out)
    }

    /// All closed-form solutions as joint values `q` (not wrapped, not limit-checked), with
    /// their branches and singular flags.
    pub fn ik_unlimited(
        &self,
        world_t_tool: &Pose,
        seed: &Joints,
    ) -> Result<Vec<([f64; 6], IkBranch, Singularity)>, IkError> {
        let chain = self
            .solver
            .dh()
            .ok_or(IkError::NotAnalytic(self.solver.label()))?;
        let base_t_tool = self.mount.inverse() * world_t_tool;
        let t06 = LinkFrame::from_pose(&if chain.exact {
            // DH robot files: frame 0 is the base and frame 6 the flange.
            base_t_tool * self.tool.inverse()
        } else {
            chain.base_t_0.inverse() * base_t_tool * (chain.t6_t_flange * self.tool).inverse()
        });
        if t06.r.iter().chain(t06.p.iter()).any(|v| !v.is_finite()) {
            return Err(IkError::NotFinite);
        }
        let dh = &chain.dh;
        let seed_theta: [f64; 6] = std::array::from_fn(|i| dh[i].theta(seed[i]));
        let raw = match &self.solver {
            Solver::SphericalWrist(c) => opw::solve(c, &t06, &seed_theta)?,
            Solver::ThreeParallel(c) => ur::solve(c, &t06, &seed_theta)?,
            other => return Err(IkError::NotAnalytic(other.label())),
        };
        Ok(raw
            .into_iter()
            .map(|(th, b, s)| (std::array::from_fn(|i| dh[i].q(th[i])), b, s))
            .collect())
    }
}

/// The cosine of the elbow's angle for a wrist `√w2` from the shoulder, with upper arm `a2` and
/// forearm `l` (`l2 = l²`, as the solver has it); or how far out of reach that is (m). Within
/// 1e-10 of ±1 counts as ±1.
pub(crate) fn elbow_cosine(w2: f64, a2: f64, (l, l2): (f64, f64)) -> Result<f64, f64> {
    let c = (w2 - a2 * a2 - l2) / (2.0 * a2 * l);
    if c.abs() <= 1.0 {
        Ok(c)
    } else if c.abs() < 1.0 + 1e-10 {
        Ok(c.signum())
    } else {
        let w = w2.sqrt();
        Err(if c > 0.0 {
            w - (a2.abs() + l.abs())
        } else {
            (a2.abs() - l.abs()).abs() - w
        })
    }
}
