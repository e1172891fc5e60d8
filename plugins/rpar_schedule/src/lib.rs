//! The app-wide ordering table and the workflow states. Plugins put their systems in an
//! [`AppSystems`] set; the app chains the sets once (`rpar::app::configure`).

use bevy::prelude::*;

pub mod workflow;
pub use workflow::{
    Methodology, Navigate, SessionCommand, SessionStatus, Step, Workflow, WorkflowFacts,
    WorkflowPlugin,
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

/// A long computation on the `AsyncComputeTaskPool`, held by the entity it belongs to. The
/// computation gets a core `JobControl`: its progress is readable here each frame, and
/// [`Job::cancel`] (or dropping the job, as removing the component does) asks it to stop at its
/// next check.
pub struct Job<T> {
    task: bevy::tasks::Task<T>,
    cancel: std::sync::Arc<std::sync::atomic::AtomicBool>,
    progress: std::sync::Arc<std::sync::Mutex<rpar_core::job::Progress>>,
    started: std::time::Instant,
}

impl<T: Send + 'static> Job<T> {
    /// Starts `work` on the async compute pool.
    pub fn spawn(work: impl FnOnce(&rpar_core::job::JobControl) -> T + Send + 'static) -> Self {
        use std::sync::{Arc, Mutex, atomic::AtomicBool};
        let cancel = Arc::new(AtomicBool::new(false));
        let progress = Arc::new(Mutex::new(rpar_core::job::Progress::default()));
        let (c, p) = (cancel.clone(), progress.clone());
        let task = bevy::tasks::AsyncComputeTaskPool::get().spawn(async move {
            let report = move |x: &rpar_core::job::Progress| {
                if let Ok(mut slot) = p.lock() {
                    *slot = x.clone();
                }
            };
            let control = rpar_core::job::JobControl {
                cancel: Some(&c),
                progress: Some(&report),
            };
            work(&control)
        });
        Self {
            task,
            cancel,
            progress,
            started: std::time::Instant::now(),
        }
    }

    /// The result, once the work is done.
    pub fn poll(&mut self) -> Option<T> {
        bevy::tasks::futures::check_ready(&mut self.task)
    }

    /// The latest progress and the seconds since the start.
    pub fn progress(&self) -> (rpar_core::job::Progress, f64) {
        let p = self.progress.lock().map(|p| p.clone()).unwrap_or_default();
        (p, self.started.elapsed().as_secs_f64())
    }

    /// Asks the work to stop.
    pub fn cancel(&self) {
        self.cancel
            .store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

impl<T> Drop for Job<T> {
    fn drop(&mut self) {
        self.cancel
            .store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// What a job is doing, copied from it each frame.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct JobProgress {
    /// Iterations so far.
    pub iteration: usize,
    /// The job's own measure of how far it has to go (planner: best distance to the goal, rad;
    /// learner: SSE).
    pub best: f64,
    /// Phase name.
    pub phase: String,
    /// Seconds since the job started.
    pub elapsed: f64,
    /// The job's named figures (a learner's α, β, γ).
    pub values: Vec<(&'static str, f64)>,
}

impl JobProgress {
    /// From a job's progress.
    pub fn of<T: Send + 'static>(job: &Job<T>) -> Self {
        let (p, elapsed) = job.progress();
        Self {
            iteration: p.iteration,
            best: p.best,
            phase: p.phase.to_string(),
            elapsed,
            values: p.values,
        }
    }
}

/// Stop the job on this entity.
#[derive(EntityEvent, Debug, Clone, Copy)]
pub struct CancelJob {
    /// The entity holding the job.
    pub entity: Entity,
}
