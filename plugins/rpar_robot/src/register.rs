//! Registering the real robot in the window: the user drives the real robot to a pose, types
//! its joints, and the flange marker's observed pose is taken with them; the pairs are solved by
//! the core (`rpar_core::register`, `A_i·Y = X·B_i`), and the mount is accepted, so the virtual
//! robot stands where the real one does.

use bevy::prelude::*;
use rpar_core::pose::{Pose, distance};
use rpar_core::register::{
    Pair, RegisterError, RegisterSettings, Registration, format_pairs_csv, parse_pairs_csv,
    register_pairs,
};
use rpar_core::robot::Joints;

use rpar_schedule::Notice;

use crate::{JointState, Robot};

/// One recorded pose of the real robot: its joints (rad) and the flange marker's pose in B as
/// the tracker saw it.
pub use rpar_core::register::JointPair as RecordedPair;

/// The registration being made: the pairs recorded, the last solve, the accepted mount.
#[derive(Resource, Debug, Clone, Default)]
pub struct RobotRegistration {
    /// Pairs in the order they were recorded.
    pub pairs: Vec<RecordedPair>,
    /// The last solve, or why it failed.
    pub result: Option<Result<Registration, RegisterError>>,
    /// The registration whose mount the robot stands on, if one was accepted.
    pub accepted: Option<Registration>,
    /// The robot's mount before the first accepted registration.
    pub previous_mount: Option<Pose>,
    /// What the last command did.
    pub message: Option<Notice>,
    /// The registration the loaded scene records (its pairs are not in the scene).
    pub recorded: Option<RecordedRegistration>,
}

/// A registration as a scene records it: its residual and the mount's uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedRegistration {
    /// RMS residual (mm).
    pub rms_mm: f64,
    /// 1σ of the mount's position (mm).
    pub sigma_mm: f64,
}

impl RobotRegistration {
    /// The `(RMS, 1σ)` (mm) of the registration the robot stands on: the one accepted here, else
    /// the one the scene records.
    pub fn residuals_mm(&self) -> Option<(f64, f64)> {
        self.accepted
            .as_ref()
            .map(|a| (a.rms_mm, a.sigma_mm))
            .or(self.recorded.map(|r| (r.rms_mm, r.sigma_mm)))
    }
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
    /// Replace the pairs with those of a pairs CSV (`q1..qn,x,y,z,qw,qx,qy,qz`, as `Save`
    /// writes it and `rpar register --pairs FILE.csv` reads it).
    Load(std::path::PathBuf),
    /// Write the pairs as a pairs CSV (atomically).
    Save(std::path::PathBuf),
    /// A scene was loaded: forget this session's pairs and solves, and keep what the scene
    /// records.
    Restore(Option<RecordedRegistration>),
}

/// `base_T_flange` of the robot's model: its base at the origin, no tool.
fn flange_pose(robot: &Robot, q: &Joints) -> Pose {
    let mut m = robot.model.clone();
    m.mount = Pose::identity();
    m.tool = Pose::identity();
    m.fk(q)
}

/// The pairs of a pairs CSV, each row's joints inside the robot's limits; or what is wrong, with
/// the file and line. Nothing changes when any row is wrong.
fn load_pairs(robot: &Robot, path: &std::path::Path) -> Result<Vec<RecordedPair>, PairsError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| PairsError::Read {
        path: name.clone(),
        source: e,
    })?;
    let rows = parse_pairs_csv(&text, &name, robot.model.dof())?;
    rows.into_iter()
        .map(|(line, p)| {
            if robot.model.within_limits(&p.q, 1e-9) {
                Ok(p)
            } else {
                Err(PairsError::OutsideLimits {
                    path: name.clone(),
                    line,
                    robot: robot.model.name.clone(),
                })
            }
        })
        .collect()
}

/// Why a pairs file could not be loaded or saved.
#[derive(Debug, thiserror::Error)]
pub enum PairsError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A row is malformed.
    #[error(transparent)]
    Csv(#[from] rpar_core::io::CsvError),
    /// A row's joints are outside the robot's limits.
    #[error("{path}:{line}: the joints are outside {robot}'s limits")]
    OutsideLimits {
        /// The file.
        path: String,
        /// The row's line.
        line: usize,
        /// The robot.
        robot: String,
    },
    /// The file could not be written.
    #[error("{path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

/// Applies [`RegisterCommand`]s.
pub(crate) fn registration(
    mut commands: MessageReader<RegisterCommand>,
    mut reg: ResMut<RobotRegistration>,
    mut robots: Query<(&mut Robot, &mut JointState)>,
) {
    for c in commands.read() {
        let Some((mut robot, mut joints)) = robots.iter_mut().next() else {
            reg.message = Some(Notice::Failed("there is no robot".into()));
            continue;
        };
        match c {
            RegisterCommand::Record { q, observed } => {
                if q.len() != robot.model.dof() || !robot.model.within_limits(q, 1e-9) {
                    reg.message = Some(Notice::Failed(format!(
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
                reg.message = Some(Notice::Done(format!("pair {} recorded", reg.pairs.len())));
            }
            RegisterCommand::Drop(i) => {
                if *i < reg.pairs.len() {
                    reg.pairs.remove(*i);
                    reg.result = None;
                    reg.message = Some(Notice::Done(format!("pair {} dropped", i + 1)));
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
                    Ok(s) => Notice::Done(format!(
                        "solved: {:.2} mm, {:.3}° RMS; mount ±{:.2} mm, ±{:.3}° (1σ)",
                        s.rms_mm, s.rms_deg, s.sigma_mm, s.sigma_deg
                    )),
                    Err(e) => Notice::failed(e),
                });
                reg.result = Some(r);
            }
            RegisterCommand::Accept => {
                let Some(Ok(solved)) = reg.result.clone() else {
                    reg.message = Some(Notice::Failed("solve first".into()));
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
                reg.message = Some(Notice::Done(format!(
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
            RegisterCommand::Restore(recorded) => {
                *reg = RobotRegistration {
                    recorded: *recorded,
                    ..RobotRegistration::default()
                };
            }
            RegisterCommand::Load(path) => {
                reg.message = Some(match load_pairs(&robot, path) {
                    Ok(pairs) => {
                        let msg = format!(
                            "{} pairs loaded from {} (replacing {})",
                            pairs.len(),
                            path.display(),
                            reg.pairs.len()
                        );
                        reg.pairs = pairs;
                        reg.result = None;
                        Notice::Done(msg)
                    }
                    Err(e) => Notice::failed(e),
                });
            }
            RegisterCommand::Save(path) => {
                let text = format_pairs_csv(robot.model.dof(), &reg.pairs);
                reg.message = Some(Notice::of(
                    rpar_core::io::write_atomic(path, text.as_bytes())
                        .map(|()| format!("{} pairs saved to {}", reg.pairs.len(), path.display()))
                        .map_err(|e| PairsError::Write {
                            path: path.display().to_string(),
                            source: e,
                        }),
                ));
            }
        }
    }
}
