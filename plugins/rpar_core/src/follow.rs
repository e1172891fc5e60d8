//! Following a learned curve (§4.3): the start frame from the probe, rotation-minimising frames
//! along the curve, the fixed curve-to-wrist (tool) transform, IK at every sample on one
//! continuous branch, the CFV checked at and between samples, and — where that fails — a search
//! over the roll about the curve's axis for one that works.
//!
//! **Frames.** The curve frame's Y axis is the tangent; at the start, X is the probe tip's
//! projection onto the plane normal to Y, and `Z = X × Y` (right-handed, as in the paper). Later
//! frames come from the double-reflection method (Wang, Jüttler, Zheng and Liu 2008), which
//! carries the frame with minimal twist.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::ik::IkBranch;
use crate::job::{JobControl, Progress};
use crate::pose::Pose;
use crate::robot::{Joints, RobotModel};
use crate::validity::Validator;

/// One frame along the curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurveFrame {
    /// Arc length from the start (m).
    pub s: f64,
    /// Origin: the curve point (m, base frame).
    pub p: Vector3<f64>,
    /// Columns X, Y (tangent), Z.
    pub r: Matrix3<f64>,
}

/// Why following fails at a sample.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FollowFailReason {
    /// The wrist pose has no IK solution (out of reach or past the limits).
    Unreachable {
        /// The IK error.
        message: String,
    },
    /// The nearest solution is on another branch or jumps too far: the arm would flip.
    BranchFlip {
        /// 1-based joint that jumps most.
        joint: usize,
        /// Its jump (rad).
        jump: f64,
    },
    /// The configuration, or the motion from the previous sample, is not valid.
    Invalid {
        /// Why.
        message: String,
    },
}

/// Where following fails.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FollowFailure {
    /// Sample index.
    pub index: usize,
    /// Arc length there (m).
    pub s: f64,
    /// The curve point (m, base frame).
    pub point: Vector3<f64>,
    /// Why.
    pub reason: FollowFailReason,
}

/// A roll that was tried.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RollAttempt {
    /// Roll about the curve's Y axis (rad).
    pub roll: f64,
    /// The first failure, or `None` if this roll works.
    pub failure: Option<FollowFailure>,
}

/// Settings of the follower.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FollowSettings {
    /// Largest joint change between samples on one branch (rad).
    pub max_joint_step: f64,
    /// Roll search step (rad); rolls are tried by increasing magnitude up to ±180°.
    pub roll_step: f64,
    /// Tool speed along the curve for the timing (m/s).
    pub speed: f64,
    /// Seed configuration for the first sample's IK.
    pub seed: Option<Joints>,
}

impl Default for FollowSettings {
    fn default() -> Self {
        Self {
            max_joint_step: 0.3,
            roll_step: 10f64.to_radians(),
            speed: 0.02,
            seed: None,
        }
    }
}

/// A successful follow path.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FollowOutcome {
    /// Joint configuration at each sample.
    pub q: Vec<Joints>,
    /// Time of each sample (s): the tool speed, slowed where a joint would exceed its limit.
    pub t: Vec<f64>,
    /// The frames (with the roll applied).
    pub frames: Vec<CurveFrame>,
    /// The roll that works (rad).
    pub roll: f64,
    /// Every roll tried, in order.
    pub attempts: Vec<RollAttempt>,
    /// The IK branch followed (`None` for the numerical solvers, which follow by continuity).
    pub branch: Option<IkBranch>,
}

/// Why no follow path exists.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[non_exhaustive]
pub enum FollowError {
    /// Fewer than two samples, or a degenerate curve.
    #[error("the curve needs at least two distinct samples")]
    Curve,
    /// The probe tip lies on the curve's tangent line at the start, so X is undefined.
    #[error(
        "the probe tip lies on the tangent at the start of the curve: move it off the curve's axis to set the X axis"
    )]
    StartX,
    /// No roll works; every attempt with its first failure.
    #[error("no roll about the curve axis gives a valid path ({} tried); at roll 0 it fails at sample {} (s = {:.3} m)", attempts.len(), attempts.first().and_then(|a| a.failure.as_ref()).map_or(0, |f| f.index), attempts.first().and_then(|a| a.failure.as_ref()).map_or(0.0, |f| f.s))]
    NoRoll {
        /// The attempts.
        attempts: Vec<RollAttempt>,
    },
    /// The caller cancelled.
    #[error("cancelled")]
    Cancelled,
}

/// Unit tangents by central differences (one-sided at the ends).
pub fn tangents(points: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (points[b] - points[a])
                .try_normalize(1e-15)
                .unwrap_or_else(Vector3::y)
        })
        .collect()
}

/// The start frame of §4.3: Y the tangent, X the probe tip's projection on the normal plane,
/// `Z = X × Y`.
pub fn start_frame(
    p0: &Vector3<f64>,
    tangent: &Vector3<f64>,
    probe_tip: &Vector3<f64>,
) -> Option<Matrix3<f64>> {
    let y = tangent.try_normalize(1e-12)?;
    let d = probe_tip - p0;
    let x = (d - y * d.dot(&y)).try_normalize(1e-6)?;
    let z = x.cross(&y);
    Some(Matrix3::from_columns(&[x, y, z]))
}

/// Rotation-minimising frames by double reflection, starting from `first` (columns X, Y, Z with
/// Y along the first tangent).
pub fn rotation_minimising_frames(
    points: &[Vector3<f64>],
    tangents: &[Vector3<f64>],
    first: &Matrix3<f64>,
) -> Vec<Matrix3<f64>> {
    let mut out = Vec::with_capacity(points.len());
    let mut r = first.column(0).into_owned();
    out.push(*first);
    for i in 0..points.len().saturating_sub(1) {
        let v1 = points[i + 1] - points[i];
        let c1 = v1.dot(&v1);
        let (t0, t1) = (tangents[i], tangents[i + 1]);
        let (rl, tl) = if c1 > 0.0 {
            (
                r - v1 * (2.0 / c1 * v1.dot(&r)),
                t0 - v1 * (2.0 / c1 * v1.dot(&t0)),
            )
        } else {
            (r, t0)
        };
        let v2 = t1 - tl;
        let c2 = v2.dot(&v2);
        let rn = if c2 > 0.0 {
            rl - v2 * (2.0 / c2 * v2.dot(&rl))
        } else {
            rl
        };
        // Re-orthonormalise against drift.
        let x = (rn - t1 * rn.dot(&t1)).normalize();
        let z = x.cross(&t1);
        out.push(Matrix3::from_columns(&[x, t1, z]));
        r = x;
    }
    out
}

/// The default curve-to-wrist transform for a robot: the tool's z axis points along −X (from
/// the probe side onto the curve), its y axis along the curve, and the tool frame stands back
/// so that the far end of the end-effector cylinder touches the curve.
pub fn default_curve_t_tool(robot: &RobotModel) -> Pose {
    let r = Matrix3::from_columns(&[Vector3::z(), Vector3::y(), -Vector3::x()]);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let ee = &robot.end_effector;
    let tip = ee.tool_t_cylinder * nalgebra::Point3::new(0.0, 0.0, ee.length);
    // In the tool frame the tip is at `tip`; put it on the curve point.
    Pose::from_parts((-(rot * tip.coords)).into(), rot)
}

/// Follows `points` (samples along the curve, evenly spaced in arc length) from the start frame
/// set by `probe_tip`, with the fixed `curve_t_tool`.
pub fn follow(
    v: &Validator,
    points: &[Vector3<f64>],
    probe_tip: &Vector3<f64>,
    curve_t_tool: &Pose,
    settings: &FollowSettings,
    control: &JobControl,
) -> Result<FollowOutcome, FollowError> {
    if points.len() < 2 {
        return Err(FollowError::Curve);
    }
    let tan = tangents(points);
    let first = start_frame(&points[0], &tan[0], probe_tip).ok_or(FollowError::StartX)?;
    let base_frames = rotation_minimising_frames(points, &tan, &first);
    let mut s = vec![0.0];
    for w in points.windows(2) {
        s.push(s[s.len() - 1] + (w[1] - w[0]).norm());
    }
    if s[s.len() - 1] <= 0.0 {
        return Err(FollowError::Curve);
    }
    let robot = v.robot();
    let seed = settings.seed.unwrap_or(robot.home);
    let mut rolls = vec![0.0];
    let step = settings.roll_step.abs().max(1e-3);
    let mut k = 1;
    while k as f64 * step <= std::f64::consts::PI + 1e-9 {
        rolls.push(k as f64 * step);
        if (k as f64 * step) < std::f64::consts::PI - 1e-9 {
            rolls.push(-(k as f64) * step);
        }
        k += 1;
    }
    let mut attempts = Vec::new();
    for (ai, &roll) in rolls.iter().enumerate() {
        if control.cancelled() {
            return Err(FollowError::Cancelled);
        }
        control.report(&Progress {
            iteration: ai,
            best: roll,
            phase: "roll",
            ..Default::default()
        });
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), roll);
        let frames: Vec<CurveFrame> = base_frames
            .iter()
            .zip(points)
            .zip(&s)
            .map(|((r, p), &si)| CurveFrame {
                s: si,
                p: *p,
                r: r * ry.matrix(),
            })
            .collect();
        let targets: Vec<Pose> = frames
            .iter()
            .map(|f| {
                let rot =
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(f.r));
                Pose::from_parts(f.p.into(), rot) * curve_t_tool
            })
            .collect();
        match follow_one(v, &targets, &frames, &seed, settings) {
            Ok((q, branch)) => {
                attempts.push(RollAttempt {
                    roll,
                    failure: None,
                });
                let t = timing(robot, &q, &s, settings.speed);
                return Ok(FollowOutcome {
                    q,
                    t,
                    frames,
                    roll,
                    attempts,
                    branch,
                });
            }
            Err(f) => attempts.push(RollAttempt {
                roll,
                failure: Some(f),
            }),
        }
    }
    Err(FollowError::NoRoll { attempts })
}

/// One roll: every first-sample solution in turn (nearest the seed first), carried along the
/// curve; the attempt that gets farthest gives the failure.
fn follow_one(
    v: &Validator,
    targets: &[Pose],
    frames: &[CurveFrame],
    seed: &Joints,
    settings: &FollowSettings,
) -> Result<(Vec<Joints>, Option<IkBranch>), FollowFailure> {
    let robot = v.robot();
    let fail = |i: usize, reason: FollowFailReason| FollowFailure {
        index: i,
        s: frames[i].s,
        point: frames[i].p,
        reason,
    };
    let starts = robot.ik(&targets[0], seed).map_err(|e| {
        fail(
            0,
            FollowFailReason::Unreachable {
                message: e.to_string(),
            },
        )
    })?;
    let mut best: Option<FollowFailure> = None;
    for start in starts {
        if let Err(r) = v.check(&start.q) {
            let f = fail(
                0,
                FollowFailReason::Invalid {
                    message: r.to_string(),
                },
            );
            if best.as_ref().is_none_or(|b| b.index <= f.index) {
                best = Some(f);
            }
            continue;
        }
        let mut q = vec![start.q];
        let mut failure = None;
        for i in 1..targets.len() {
            let prev = q[i - 1];
            // The nearest solution: for the numerical solvers, a solve from the previous
            // sample, which follows the curve by continuity.
            let sol = match robot.ik_nearest(&targets[i], &prev) {
                Ok(s) => Some(s),
                Err(e) => {
                    failure = Some(fail(
                        i,
                        FollowFailReason::Unreachable {
                            message: e.to_string(),
                        },
                    ));
                    break;
                }
            };
            let Some(sol) = sol else { break };
            let d = (sol.q - prev).abs();
            let (j, jump) = d.argmax();
            if (sol.branch != start.branch && !sol.singular.any()) || jump > settings.max_joint_step
            {
                failure = Some(fail(i, FollowFailReason::BranchFlip { joint: j + 1, jump }));
                break;
            }
            if let Err(e) = v.check_segment_from_valid(&prev, &sol.q) {
                failure = Some(fail(
                    i,
                    FollowFailReason::Invalid {
                        message: e.reason.to_string(),
                    },
                ));
                break;
            }
            q.push(sol.q);
        }
        match failure {
            None => return Ok((q, start.branch)),
            Some(f) => {
                if best.as_ref().is_none_or(|b| b.index < f.index) {
                    best = Some(f);
                }
            }
        }
    }
    Err(best.unwrap_or_else(|| {
        fail(
            0,
            FollowFailReason::Unreachable {
                message: "no solution inside the limits".into(),
            },
        )
    }))
}

/// Sample times at the tool speed, stretched where a joint would pass its speed limit.
fn timing(robot: &RobotModel, q: &[Joints], s: &[f64], speed: f64) -> Vec<f64> {
    let vmax = robot.vmax();
    let speed = if speed.is_finite() && speed > 0.0 {
        speed
    } else {
        0.02
    };
    let mut t = vec![0.0];
    for i in 1..q.len() {
        let mut dt = (s[i] - s[i - 1]) / speed;
        for j in 0..robot.dof() {
            dt = dt.max((q[i][j] - q[i - 1][j]).abs() / vmax[j]);
        }
        t.push(t[i - 1] + dt);
    }
    t
}
