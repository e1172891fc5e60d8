//! Registering the real robot in the window: the user drives the real robot to a pose, types
//! its joints, and the flange marker's observed pose is taken with them; the pairs are solved by
//! the core (`rpar_core::register`, `A_i·Y = X·B_i`), and the mount is accepted, so the virtual
//! robot stands where the real one does.

use bevy::prelude::*;
use rpar_core::pose::{Pose, distance};
use rpar_core::register::{Pair, RegisterSettings, Registration, register_pairs};
use rpar_core::robot::Joints;

use crate::{JointState, Robot};

/// One recorded pose of the real robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedPair {
    /// The real robot's joints (rad).
    pub q: Joints,
    /// `B_T_marker`: the flange marker as the tracker saw it.
    pub observed: Pose,
}

/// The registration being made: the pairs recorded, the last solve, the accepted mount.
#[derive(Resource, Debug, Clone, Default)]
pub struct RobotRegistration {
    /// Pairs in the order they were recorded.
    pub pairs: Vec<RecordedPair>,
    /// The last solve, or why it failed.
    pub result: Option<Result<Registration, String>>,
    /// The registration whose mount the robot stands on, if one was accepted.
    pub accepted: Option<Registration>,
    /// The robot's mount before the first accepted registration.
    pub previous_mount: Option<Pose>,
    /// What the last command did.
    pub message: Option<Result<String, String>>,
}

/// What the registration tool asks.
#[derive(Message, Debug, Clone, PartialEq)]
pub enum RegisterCommand {
    /// Record the real robot's joints with the flange marker's observed pose in B.
    Record {
        /// Joints (rad).
        q: Joints,
        /// `B_T_marker`.
        observed: Pose,
    },
    /// Drop the pair at this index.
    Drop(usize),
    /// Solve with the pairs recorded.
    Solve,
    /// Put the robot on the solved mount.
    Accept,
    /// Forget the pairs and the solve (the mount stays).
    Clear,
}

/// `base_T_flange` of the robot's model: its base at the origin, no tool.
fn flange_pose(robot: &Robot, q: &Joints) -> Pose {
    let mut m = robot.model.clone();
    m.mount = Pose::identity();
    m.tool = Pose::identity();
    m.fk(q)
}

/// Applies [`RegisterCommand`]s.
pub(crate) fn registration(
    mut commands: MessageReader<RegisterCommand>,
    mut reg: ResMut<RobotRegistration>,
    mut robots: Query<(&mut Robot, &mut JointState)>,
) {
    for c in commands.read() {
        let Some((mut robot, mut joints)) = robots.iter_mut().next() else {
            reg.message = Some(Err("there is no robot".into()));
            continue;
        };
        match c {
            RegisterCommand::Record { q, observed } => {
                if q.len() != robot.model.dof() || !robot.model.within_limits(q, 1e-9) {
                    reg.message = Some(Err(format!(
                        "pair refused: the joints must be {} values inside {}'s limits",
                        robot.model.dof(),
                        robot.model.name
                    )));
                    continue;
                }
                reg.pairs.push(RecordedPair {
                    q: *q,
                    observed: *observed,
                });
                reg.result = None;
                reg.message = Some(Ok(format!("pair {} recorded", reg.pairs.len())));
            }
            RegisterCommand::Drop(i) => {
                if *i < reg.pairs.len() {
                    reg.pairs.remove(*i);
                    reg.result = None;
                    reg.message = Some(Ok(format!("pair {} dropped", i + 1)));
                }
            }
            RegisterCommand::Solve => {
                let pairs: Vec<Pair> = reg
                    .pairs
                    .iter()
                    .map(|p| Pair {
                        robot: flange_pose(&robot, &p.q),
                        observed: p.observed,
                    })
                    .collect();
                let r = register_pairs(&pairs, &RegisterSettings::default());
                reg.message = Some(match &r {
                    Ok(s) => Ok(format!(
                        "solved: {:.2} mm, {:.3}° RMS; mount ±{:.2} mm, ±{:.3}° (1σ)",
                        s.rms_mm, s.rms_deg, s.sigma_mm, s.sigma_deg
                    )),
                    Err(e) => Err(e.to_string()),
                });
                reg.result = Some(r.map_err(|e| e.to_string()));
            }
            RegisterCommand::Accept => {
                let Some(Ok(solved)) = reg.result.clone() else {
                    reg.message = Some(Err("solve first".into()));
                    continue;
                };
                let before = robot.model.mount;
                if reg.previous_mount.is_none() {
                    reg.previous_mount = Some(before);
                }
                robot.model.mount = solved.mount;
                // The links follow the new mount.
                joints.set_changed();
                let (dp, da) = distance(&before, &solved.mount);
                reg.message = Some(Ok(format!(
                    "the robot now stands where the real one does: moved {:.1} mm and {:.2}°",
                    dp * 1e3,
                    da.to_degrees()
                )));
                reg.accepted = Some(solved);
            }
            RegisterCommand::Clear => {
                reg.pairs.clear();
                reg.result = None;
                reg.message = None;
            }
        }
    }
}
