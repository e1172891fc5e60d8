//! `rpar_core`: the Bevy-free algorithms of rpar — robot models, kinematics, gravity torque and
//! the numeric building blocks every later stage (CFV, planners, curve learning) is built on.
//!
//! Units are SI (metres, radians, kilograms, N·m); frames are right-handed, and a pose names its
//! frames (`base_T_tool` maps tool coordinates into base coordinates).

pub mod board;
pub mod camera;
pub mod cfv;
pub mod curve;
pub mod dynamics;
pub mod follow;
pub mod ik;
pub mod io;
pub mod job;
pub mod joints;
pub mod kinematics;
pub mod plan;
pub mod pose;
pub mod program;
pub mod register;
pub mod rng;
pub mod robot;
pub mod scenario;
pub mod teach;
pub mod tracking;
pub mod validity;

pub use ik::{IkBranch, IkError, IkSolution, Singularity};
pub use kinematics::{ChainFrames, LinkFrame};
pub use pose::Pose;
pub use robot::{Joints, RobotError, RobotModel};
