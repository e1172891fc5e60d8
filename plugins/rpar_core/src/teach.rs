//! Probe-driven teaching: one step of moving the robot towards a tool target shown by the probe.
//! The IK solution nearest the current joints is taken; a target out of reach or past a limit is
//! refused and the robot stays where it is; where the nearest solution would jump (a branch or
//! wrist flip near a singularity) the step is damped least squares instead, so the arm never
//! jumps. Every step respects the joint speed limits.

use nalgebra::{Matrix6, Vector6};
use serde::Serialize;

use crate::ik::IkError;
use crate::pose::Pose;
use crate::robot::{Joints, RobotModel};

/// Settings of probe-driven teaching.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeachSettings {
    /// A nearest IK solution further than this from the current joints (rad, any joint) counts
    /// as a jump and is approached by damped least squares instead.
    pub jump_rad: f64,
    /// Largest damping factor λ of the damped least-squares step (at a singularity).
    pub damping: f64,
    /// Manipulability below which damping sets in (fraction of the robot's reach cubed).
    pub manipulability_threshold: f64,
    /// A joint this close to a limit (rad) is reported as at the limit.
    pub limit_margin: f64,
    /// Fraction of each joint's maximum speed used.
    pub speed_scale: f64,
}

impl Default for TeachSettings {
    fn default() -> Self {
        Self {
            jump_rad: 0.35,
            damping: 0.08,
            manipulability_threshold: 0.01,
            limit_margin: 2f64.to_radians(),
            speed_scale: 1.0,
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

/// Limits each joint's change to what its speed allows in `dt`.
fn clamp_speed(robot: &RobotModel, dq: &Joints, dt: f64, s: &TeachSettings) -> (Joints, bool) {
    let v = robot.vmax();
    let mut out = *dq;
    let mut clamped = false;
    for i in 0..robot.dof() {
        let m = v[i] * s.speed_scale * dt;
        if out[i].abs() > m {
            out[i] = out[i].signum() * m;
            clamped = true;
        }
    }
    (out, clamped)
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
    let jump = dq.amax() > s.jump_rad;
    let (step, damped) = if jump {
        // A branch or wrist flip: creep towards the pose in Cartesian terms instead.
        let mut qn = *q;
        for _ in 0..3 {
            qn += dls_step(robot, &qn, world_t_tool, s);
        }
        (qn - q, true)
    } else {
        (dq, false)
    };
    let (step, clamped) = clamp_speed(robot, &step, dt.max(0.0), s);
    let mut qn = q + step;
    let (lo, hi) = robot.limits();
    for i in 0..robot.dof() {
        qn[i] = qn[i].clamp(lo[i], hi[i]);
    }
    if !clamped && !jump {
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
