//! Direct control of the robot, like a teach pendant: [`SetJoints`] (joint sliders, playback,
//! a selected configuration) and [`Jog`] (Cartesian steps in XYZ and RPY, in the base or the
//! tool frame, through the same IK teaching step the probe uses). Either takes the robot off the
//! probe.

use bevy::prelude::*;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rpar_core::robot::Joints;

use crate::{JointState, ProbeTool, Robot, RobotStatus, ToolTarget};

/// Put the robot at these joints (rad), clamped into the limits.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct SetJoints(pub Joints);

/// The frame a jog is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JogFrame {
    /// The base frame B: translations along B's axes, rotations about B's axes through the tool
    /// point.
    #[default]
    Base,
    /// The tool frame: along and about the tool's own axes.
    Tool,
}

/// One Cartesian jog step of the tool.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct Jog {
    /// Frame of the step.
    pub frame: JogFrame,
    /// 0..3 translate along x, y, z (m); 3..6 rotate about x, y, z (rad).
    pub axis: usize,
    /// Size of the step (m or rad, signed).
    pub amount: f64,
}

impl Jog {
    /// `base_T_tool` after this step from `base_t_tool`.
    pub fn apply(&self, base_t_tool: &rpar_core::pose::Pose) -> rpar_core::pose::Pose {
        let mut axis = Vector3::zeros();
        axis[self.axis % 3] = 1.0;
        let delta = if self.axis < 3 {
            rpar_core::pose::Pose::from_parts(
                Translation3::from(axis * self.amount),
                UnitQuaternion::identity(),
            )
        } else {
            rpar_core::pose::Pose::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_scaled_axis(axis * self.amount),
            )
        };
        match self.frame {
            JogFrame::Tool => base_t_tool * delta,
            JogFrame::Base => {
                let p = base_t_tool.translation;
                let r = delta.rotation * base_t_tool.rotation;
                rpar_core::pose::Pose::from_parts(
                    Translation3::from(p.vector + delta.translation.vector),
                    r,
                )
            }
        }
    }
}

/// Applies [`SetJoints`] and [`Jog`] (in `AppSystems::Robot`, before teaching).
pub(crate) fn direct_control(
    mut set: MessageReader<SetJoints>,
    mut jogs: MessageReader<Jog>,
    mut tool: Option<ResMut<ProbeTool>>,
    mut robots: Query<(&Robot, &mut JointState, &mut ToolTarget, &mut RobotStatus)>,
) {
    let last_set = set.read().last().copied();
    let jogs: Vec<Jog> = jogs.read().copied().collect();
    if last_set.is_none() && jogs.is_empty() {
        return;
    }
    if let Some(t) = tool.as_mut()
        && t.drive
    {
        t.drive = false;
    }
    for (robot, mut joints, mut target, mut status) in &mut robots {
        if let Some(SetJoints(q)) = last_set {
            if q.len() != robot.model.dof() {
                warn!(
                    "robot: {} joint values for {}, which has {}",
                    q.len(),
                    robot.model.name,
                    robot.model.dof()
                );
                continue;
            }
            let (lo, hi) = robot.model.limits();
            let q = Joints::from_fn(q.len(), |i| q[i].clamp(lo[i], hi[i]));
            joints.set_if_neq(JointState { q });
            target.set_if_neq(ToolTarget { base_t_tool: None });
            status.set_if_neq(RobotStatus::default());
        }
        if !jogs.is_empty() {
            let mut pose = target
                .base_t_tool
                .unwrap_or_else(|| robot.model.fk(&joints.q));
            for j in &jogs {
                pose = j.apply(&pose);
            }
            target.base_t_tool = Some(pose);
        }
    }
}
