//! The planner plugin: a [`PlanRequest`] entity becomes a job on the `AsyncComputeTaskPool`
//! (the robot and the CFV are copied into the task), its progress is copied into
//! [`JobProgress`] each frame, and when it finishes the entity gets a [`PlannedPath`] or a
//! [`PlanFailed`]. Triggering [`CancelJob`] on the entity, or removing its [`PlanJob`], stops the
//! search at its next iteration. All in `AppSystems::Jobs`.

use bevy::prelude::*;
use rpar_cfv::CfvVolume;
use rpar_core::plan::{PlanError, TaskPlan, TaskSettings, plan_task};
use rpar_core::robot::{Joints, RobotModel};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_robot::Robot;
use rpar_schedule::{AppSystems, Job};
pub use rpar_schedule::{CancelJob, JobProgress};

/// Plan a Class I task: start, intermediate configurations, goal.
#[derive(Component, Debug, Clone)]
pub struct PlanRequest {
    /// Task name (files are named after it).
    pub name: String,
    /// Start, intermediates and goal (rad).
    pub configurations: Vec<Joints>,
    /// Planner and post-processing settings.
    pub settings: TaskSettings,
}

type PlanResult = Result<TaskPlan, (usize, Box<PlanError>)>;

/// A running plan job.
#[derive(Component)]
pub struct PlanJob {
    job: Job<PlanResult>,
    robot: RobotModel,
}

/// The planned path of a finished request.
#[derive(Component, Debug, Clone)]
pub struct PlannedPath {
    /// The robot it was planned for.
    pub robot: RobotModel,
    /// The plan.
    pub plan: TaskPlan,
}

/// A request that found no path (or was cancelled).
#[derive(Component, Debug, Clone)]
pub struct PlanFailed {
    /// The leg that failed (0-based).
    pub leg: usize,
    /// Why.
    pub error: PlanError,
}

/// The planner plugin.
pub struct PlannerPlugin;

impl Plugin for PlannerPlugin {
    fn build(&self, app: &mut App) {
        app.add_observer(cancel_job).add_systems(
            Update,
            (spawn_jobs, poll_jobs).chain().in_set(AppSystems::Jobs),
        );
    }
}

/// Starts a job for every new request, copying the robot and the CFV into it.
fn spawn_jobs(
    mut commands: Commands,
    requests: Query<
        (Entity, &PlanRequest),
        (Without<PlanJob>, Without<PlannedPath>, Without<PlanFailed>),
    >,
    robots: Query<&Robot>,
    volume: Option<Res<CfvVolume>>,
) {
    let Some(robot) = robots.iter().next() else {
        return;
    };
    let cfv = volume.map(|v| v.0.clone()).unwrap_or_default();
    for (e, req) in &requests {
        let robot = robot.model.clone();
        let job_robot = robot.clone();
        let cfv = cfv.clone();
        let configurations = req.configurations.clone();
        let settings = req.settings.clone();
        let job = Job::spawn(move |control| {
            let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
            plan_task(&robot, &v, &configurations, &settings, control)
        });
        commands.entity(e).insert((
            PlanJob {
                job,
                robot: job_robot,
            },
            JobProgress::default(),
        ));
    }
}

/// Copies progress and turns finished jobs into their results.
fn poll_jobs(mut commands: Commands, mut jobs: Query<(Entity, &mut PlanJob, &mut JobProgress)>) {
    for (e, mut job, mut progress) in &mut jobs {
        progress.set_if_neq(JobProgress::of(&job.job));
        let Some(result) = job.job.poll() else {
            continue;
        };
        let mut ec = commands.entity(e);
        ec.remove::<PlanJob>();
        match result {
            Ok(plan) => {
                ec.insert(PlannedPath {
                    robot: job.robot.clone(),
                    plan,
                });
            }
            Err((leg, error)) => {
                ec.insert(PlanFailed { leg, error: *error });
            }
        }
    }
}

fn cancel_job(ev: On<CancelJob>, jobs: Query<&PlanJob>) {
    if let Ok(job) = jobs.get(ev.entity) {
        job.job.cancel();
    }
}
