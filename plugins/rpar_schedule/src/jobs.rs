//! Long jobs as entities: a [`Job`] runs a computation on the `AsyncComputeTaskPool` with a
//! core `JobControl` (progress out, cancel in); [`Running`] holds one of a [`JobKind`] on the
//! entity of its request; [`poll_jobs`] copies its progress into [`JobProgress`] every frame and,
//! when it is done, removes it and lets the kind write the outcome back onto the entity;
//! [`CancelJob`] on the entity stops it at its next check. The planner, the learner and the
//! follower are kinds of job.

use bevy::ecs::system::EntityCommands;
use bevy::prelude::*;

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

/// A kind of long job: what it computes and how its outcome lands on the entity.
pub trait JobKind: Send + Sync + 'static {
    /// What the computation returns.
    type Outcome: Send + 'static;
    /// What the write-back needs besides the outcome (the robot it ran for, a name).
    type Context: Send + Sync + 'static;
    /// Writes the outcome onto the job's entity (after [`Running`] is removed).
    fn write_back(entity: &mut EntityCommands, context: &Self::Context, outcome: Self::Outcome);
}

/// A running job of kind `K`, on the entity of its request.
#[derive(Component)]
pub struct Running<K: JobKind> {
    job: Job<K::Outcome>,
    context: K::Context,
}

impl<K: JobKind> Running<K> {
    /// Starts `work` on the pool; insert the pair on the request's entity.
    pub fn start(
        context: K::Context,
        work: impl FnOnce(&rpar_core::job::JobControl) -> K::Outcome + Send + 'static,
    ) -> (Self, JobProgress) {
        (
            Self {
                job: Job::spawn(work),
                context,
            },
            JobProgress::default(),
        )
    }

    /// What the write-back will get.
    pub fn context(&self) -> &K::Context {
        &self.context
    }
}

/// Copies each running job's progress and writes finished ones back (a system; put it in the
/// plugin's chain in `AppSystems::Jobs`).
pub fn poll_jobs<K: JobKind>(
    mut commands: Commands,
    mut jobs: Query<(Entity, &mut Running<K>, &mut JobProgress)>,
) {
    for (e, mut running, mut progress) in &mut jobs {
        progress.set_if_neq(JobProgress::of(&running.job));
        let Some(outcome) = running.job.poll() else {
            continue;
        };
        let mut ec = commands.entity(e);
        ec.remove::<Running<K>>();
        K::write_back(&mut ec, &running.context, outcome);
    }
}

/// Stops the job of kind `K` on the entity of a [`CancelJob`] (an observer).
pub fn cancel_jobs<K: JobKind>(ev: On<CancelJob>, jobs: Query<&Running<K>>) {
    if let Ok(running) = jobs.get(ev.entity) {
        running.job.cancel();
    }
}
