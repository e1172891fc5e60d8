//! The app-wide ordering table, the workflow states, long jobs as entities, and the bridge
//! between the core's nalgebra poses and Bevy's transforms. Plugins put their own system sets
//! in an [`AppSystems`] phase; [`configure`] chains the phases once.
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | `State<Step>`, [`Workflow`], [`WorkflowFacts`], [`SessionStatus`] | resources | the workflow plugin, on [`Navigate`], [`Fact`] and [`SessionOutcome`] messages |
//! | [`JobProgress`], [`Running`] | components | [`poll_jobs`], on the job's entity |
//! | [`SessionCommand`] | message | the UI's panels; the app carries it out |

use bevy::prelude::*;

pub mod convert;
pub mod jobs;
pub mod notice;
pub mod testing;
pub mod workflow;

pub use jobs::{CancelJob, Job, JobKind, JobProgress, Running, cancel_jobs, poll_jobs};
pub use notice::Notice;
pub use workflow::{
    Fact, Methodology, Navigate, SessionCommand, SessionOutcome, SessionStatus, Step, Workflow,
    WorkflowFacts, WorkflowPlugin, WorkflowSystems,
};

/// Chains the phases of the frame, once for the app (`rpar::app::configure`) and for each
/// headless test app. Each plugin puts its own system sets inside these.
pub fn configure(app: &mut App) {
    app.configure_sets(
        Update,
        (
            AppSystems::ReadCamera,
            AppSystems::Track,
            AppSystems::Probe,
            AppSystems::Robot,
            AppSystems::Volume,
            AppSystems::Jobs,
            AppSystems::Present,
        )
            .chain(),
    );
}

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
