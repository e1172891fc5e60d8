//! The app-wide ordering table and the workflow states. Plugins put their systems in an
//! [`AppSystems`] set; the app chains the sets once (`rpar::app::configure`).

use bevy::prelude::*;

pub mod convert;
pub mod jobs;
pub mod workflow;

pub use jobs::{CancelJob, Job, JobKind, JobProgress, Running, cancel_jobs, poll_jobs};
pub use workflow::{
    Fact, Methodology, Navigate, SessionCommand, SessionStatus, Step, Workflow, WorkflowFacts,
    WorkflowPlugin, WorkflowSystems,
};

/// The phases of one frame, in order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AppSystems {
    /// Take the newest camera frame and its detections.
    ReadCamera,
    /// Filter marker poses into the base frame.
    Track,
    /// Turn the probe (or the mouse) into a tool target.
    Probe,
    /// Joint state, IK and link transforms.
    Robot,
    /// The collision-free volume.
    Volume,
    /// Long jobs: spawn, poll, write back.
    Jobs,
    /// Drawing: camera pose, gizmos, colours.
    Present,
}

/// The pointer is over a panel: 3D interaction (mouse probe, clicks) must ignore it. Written by
/// the UI plugin.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct PointerCaptured {
    /// A panel wants the pointer.
    pub pointer: bool,
    /// A panel wants the keyboard.
    pub keyboard: bool,
}
