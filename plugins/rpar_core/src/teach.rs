//! Probe-driven teaching: one step of moving the robot towards a tool target shown by the probe.
//! The IK solution nearest the current joints is taken; a target out of reach or past a limit is
//! refused and the robot stays where it is. A tool away from its target (a new target, or one a
//! joint limit held off) moves there in joint space, towards the nearest solution. A tool on or
//! near its target whose nearest solution would jump (a branch or wrist flip near a singularity)
//! creeps by damped least squares instead, so the arm never swings round while it tracks. Every
//! step respects the joint speed limits.

use nalgebra::{Matrix6, Vector6};
use serde::Serialize;

use crate::ik::IkError;
use crate::pose::Pose;
use crate::robot::{Joints, RobotModel};

/// Settings of probe-driven teaching.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeachSettings {
    /// While the tool is near its target, a nearest IK solution further than this from the
    /// current joints (rad, any joint) counts as a jump and is approached by damped least squares
    /// instead.
    pub jump_rad: f64,
    /// Largest damping factor λ of the damped least-squares step (at a singularity).
    pub damping: f64,
    /// Manipulability below which damping sets in (fraction of the robot's reach cubed).
    pub manipulability_threshold: f64,
    /// A joint this close to a limit (rad) is reported as at the limit.
    pub limit_margin: f64,
    /// Fraction of each joint's maximum speed used.
    pub speed_scale: f64,
    /// A tool further than this from its target (m) is away from it: the robot moves there in
    /// joint space towards the nearest solution, as a joint move would, however far the joints
    /// have to turn. Only a robot on or near its target creeps in Cartesian terms.
    pub away_m: f64,
    /// A tool turned further than this from its target (rad) is away from it.
    pub away_rad: f64,
}

impl Default for TeachSettings {
    fn default() -> Self {
        Self {
            jump_rad: 0.35,
            damping: 0.08,
            manipulability_threshold: 0.01,
            limit_margin: 2f64.to_radians(),
            speed_scale: 1.0,
            away_m: 0.025,
            away_rad: 0.25,
        }
    }
}

/// What one teaching step did.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum TeachState {
    /// On the target by exact IK.
    Tracking,
    /// On the target, with a joint within the margin of its limit.
    AtLimit {
        /// 1-based joint.
        joint: usize,
    },
    /// Moving towards the target (speed limit or damping), not there yet.
    Approaching {
        /// Remaining position error (m).
        position_error: f64,
        /// Remaining orientation error (rad).
        angle_error: f64,
        /// The step was damped least squares near a singularity or branch change.
        damped: bool,
    },
    /// The target is refused: out of reach.
    OutOfReach {
        /// Why.
        message: String,
    },
    /// The target is refused: reachable only past a joint limit.
    PastLimit {
        /// Why.
        message: String,
    },
}

impl TeachState {
    /// The target was refused and the robot did not move.
    pub fn refused(&self) -> bool {
        matches!(self, Self::OutOfReach { .. } | Self::PastLimit { .. })
    }
}

/// The result of one step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeachStep {
    /// The new joints (the old ones when refused).
    pub q: Joints,
    /// What happened.
    pub state: TeachState,
}

/// The pose error `[Δp; Δθ]` from `current` to `target` in the world frame.
fn pose_error(current: &Pose, target: &Pose) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// One damped least-squares step `Δq = Jᵀ(JJᵀ + λ²I)⁻¹e` with λ growing as the manipulability
/// falls below the threshold.
fn dls_step(robot: &RobotModel, q: &Joints, target: &Pose, s: &TeachSettings) -> Joints {
    let j = robot.jacobian(q);
    let e = pose_error(&robot.fk(q), target);
    let jjt0 = &j * j.transpose();
    let w = jjt0.determinant().max(0.0).sqrt();
    let w0 = s.manipulability_threshold * robot.reach().powi(3);
    let lambda2 = if w < w0 {
        s.damping * s.damping * (1.0 - (w / w0).powi(2))
    } else {
        0.0
    };
    let jjt = jjt0 + Matrix6::identity() * lambda2.max(1e-9);
    match jjt.cholesky() {
        Some(c) => Joints::from_dvector(&(j.transpose() * c.solve(&e))),
        None => robot.zeros(),
    }
}

/// Scales a step down, all joints alike, until no joint turns faster than its speed allows in
/// `dt`. The step keeps its direction: a creep keeps its Cartesian heading, and a joint move
/// brings every joint in at once, as a controller's synchronised joint move does.
fn clamp_speed(robot: &RobotModel, dq: &Joints, dt: f64, s: &TeachSettings) -> (Joints, bool) {
    let v = robot.vmax();
    let mut scale = 1.0f64;
    for i in 0..robot.dof() {
        let m = v[i] * s.speed_scale * dt;
        if dq[i].abs() > m {
            scale = scale.min(m / dq[i].abs());
        }
    }
    (dq * scale, scale < 1.0)
}

/// `q` with each joint inside its limits.
fn clamp_limits(robot: &RobotModel, q: &Joints) -> Joints {
    let (lo, hi) = robot.limits();
    let mut out = *q;
    for i in 0..robot.dof() {
        out[i] = out[i].clamp(lo[i], hi[i]);
    }
    out
}

/// One number for a pose error: the position error plus the angle error at the robot's reach.
fn error_size(e: &Vector6<f64>, robot: &RobotModel) -> f64 {
    e.fixed_rows::<3>(0).norm() + e.fixed_rows::<3>(3).norm() * robot.reach()
}

fn near_limit(robot: &RobotModel, q: &Joints, margin: f64) -> Option<usize> {
    (0..robot.dof()).find(|&i| {
        let (lo, hi) = robot.links[i].limits;
        q[i] - lo < margin || hi - q[i] < margin
    })
}

/// Moves from `q` towards `world_t_tool` for `dt` seconds.
pub fn teach_step(
    robot: &RobotModel,
    q: &Joints,
    world_t_tool: &Pose,
    dt: f64,
    s: &TeachSettings,
) -> TeachStep {
    let nearest = match robot.ik_nearest(world_t_tool, q) {
        Ok(sol) => sol,
        Err(e) => {
            let state = match e {
                IkError::JointLimits { .. } => TeachState::PastLimit {
                    message: e.to_string(),
                },
                _ => TeachState::OutOfReach {
                    message: e.to_string(),
                },
            };
            return TeachStep { q: *q, state };
        }
    };
    let dq = nearest.q - q;
    let dt = dt.max(0.0);
    let e0 = pose_error(&robot.fk(q), world_t_tool);
    let away = e0.fixed_rows::<3>(0).norm() > s.away_m || e0.fixed_rows::<3>(3).norm() > s.away_rad;
    // Near the target, a nearest solution far off in joints is a branch or wrist flip: creep
    // towards the pose in Cartesian terms instead. A creep that gains nothing (a joint held at its
    // limit, say) gives way to the joint move, which always arrives.
    let creep = (!away && dq.amax() > s.jump_rad)
        .then(|| {
            let mut qc = *q;
            for _ in 0..3 {
                qc += dls_step(robot, &qc, world_t_tool, s);
            }
            let (step, clamped) = clamp_speed(robot, &(qc - q), dt, s);
            let qc = clamp_limits(robot, &(q + step));
            (qc, clamped)
        })
        .filter(|(qc, _)| {
            let e1 = pose_error(&robot.fk(qc), world_t_tool);
            error_size(&e1, robot) < error_size(&e0, robot) * (1.0 - 1e-6)
        });
    let damped = creep.is_some();
    let (qn, clamped) = creep.unwrap_or_else(|| {
        let (step, clamped) = clamp_speed(robot, &dq, dt, s);
        (clamp_limits(robot, &(q + step)), clamped)
    });
    if !clamped && !damped {
        let state = match near_limit(robot, &qn, s.limit_margin) {
            Some(j) => TeachState::AtLimit { joint: j + 1 },
            None => TeachState::Tracking,
        };
        return TeachStep { q: qn, state };
    }
    let e = pose_error(&robot.fk(&qn), world_t_tool);
    TeachStep {
        q: qn,
        state: TeachState::Approaching {
            position_error: e.fixed_rows::<3>(0).norm(),
            angle_error: e.fixed_rows::<3>(3).norm(),
            damped,
        },
    }
}
