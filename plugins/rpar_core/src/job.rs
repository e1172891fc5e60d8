//! Job control shared by long computations (planners, curve learning): a cancel flag checked
//! between iterations and a progress sink, so a Bevy plugin can run them on a task pool.

use std::sync::atomic::{AtomicBool, Ordering};

/// Progress of a running job.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Progress {
    /// Iterations so far.
    pub iteration: usize,
    /// The job's own figure of merit (a planner's best distance to the goal; a learner's error).
    pub best: f64,
    /// A short phase name.
    pub phase: &'static str,
    /// Named figures of the job's state (a learner's α, β, γ), for display.
    pub values: Vec<(&'static str, f64)>,
}

/// How a caller steers a job.
#[derive(Clone, Copy, Default)]
pub struct JobControl<'a> {
    /// Set to `true` to stop the job at its next check.
    pub cancel: Option<&'a AtomicBool>,
    /// Called with progress between iterations.
    pub progress: Option<&'a (dyn Fn(&Progress) + Sync)>,
}

impl std::fmt::Debug for JobControl<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JobControl")
            .field("cancel", &self.cancel)
            .finish_non_exhaustive()
    }
}

impl JobControl<'_> {
    /// No cancel flag, no progress.
    pub fn none() -> Self {
        Self::default()
    }

    /// Whether cancellation was asked for.
    pub fn cancelled(&self) -> bool {
        self.cancel.is_some_and(|c| c.load(Ordering::Relaxed))
    }

    /// Reports progress, if anyone listens.
    pub fn report(&self, p: &Progress) {
        if let Some(f) = self.progress {
            f(p);
        }
    }
}
