//! The curves plugin (Class II, §4): a [`LearnRequest`] (the traced demonstrations, optionally
//! the picked polyline) becomes a learning job on the async compute pool that ends in a
//! [`LearnedPath`] (the Bayesian network's curve and its report) or a [`CurveFailed`]; a
//! [`FollowRequest`] on an entity with a learned curve becomes a following job (start frame from
//! the probe tip, frames carried along, IK at every sample, the CFV checked along the whole
//! curve) that ends in a [`FollowedPath`] (with a playable [`Trajectory`]) or a
//! [`CurveFailed`]. All in `AppSystems::Jobs`. The window's recording, picking and drawing are
//! in [`session`].

pub mod session;

pub use session::{
    CurrentCurve, CurveCommand, CurveGeometry, CurveSettings, DemoCommand, DemoTrace,
    Demonstrations, LearnHistory, PolylineCommand, RecordInput, RecordLatch,
};

use bevy::prelude::*;
use nalgebra::Vector3;
use rpar_cfv::CfvVolume;
use rpar_core::curve::{CurveError, Demo, LearnReport, LearnSettings, LearnedCurve, learn};
use rpar_core::follow::{FollowError, FollowOutcome, FollowSettings, follow};
use rpar_core::pose::Pose;
use rpar_core::robot::RobotModel;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_robot::{Robot, Trajectory};
use rpar_schedule::{AppSystems, Job, Step};
pub use rpar_schedule::{CancelJob, JobProgress};

/// Learn a curve from demonstrations.
#[derive(Component, Debug, Clone)]
pub struct LearnRequest {
    /// Curve name (files are named after it).
    pub name: String,
    /// The traced demonstrations.
    pub demos: Vec<Demo>,
    /// The polyline picked by the user along the curve, start to end.
    pub polyline: Option<Vec<Vector3<f64>>>,
    /// Learner settings.
    pub settings: LearnSettings,
}

/// Follow the learned curve of this entity.
#[derive(Component, Debug, Clone)]
pub struct FollowRequest {
    /// The probe tip that sets the start frame (its projection onto the normal plane).
    pub probe_tip: Vector3<f64>,
    /// `curve_T_tool`: the tool frame in the curve frame.
    pub curve_t_tool: Pose,
    /// Sample spacing along the curve (m).
    pub spacing: f64,
    /// Follower settings.
    pub settings: FollowSettings,
}

/// A learning job.
#[derive(Component)]
pub struct LearnJob(Job<Result<(LearnedCurve, LearnReport), CurveError>>);

/// A following job.
#[derive(Component)]
pub struct FollowJob {
    job: Job<Result<FollowOutcome, FollowError>>,
    robot: RobotModel,
}

/// The learned curve.
#[derive(Component, Debug, Clone)]
pub struct LearnedPath {
    /// The curve.
    pub curve: LearnedCurve,
    /// How it was learned: α, β, γ, the evidence, each re-parameterisation, rejected traces.
    pub report: LearnReport,
}

/// The joint path along the curve.
#[derive(Component, Debug, Clone)]
pub struct FollowedPath {
    /// The robot it is for.
    pub robot: RobotModel,
    /// The outcome: joints and times at each sample, the roll used, every roll tried.
    pub outcome: FollowOutcome,
}

/// Why learning or following failed.
#[derive(Component, Debug, Clone)]
pub enum CurveFailed {
    /// Learning failed.
    Learn(CurveError),
    /// Following failed.
    Follow(FollowError),
}

/// The curves plugin.
pub struct CurvesPlugin;

impl Plugin for CurvesPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<RecordInput>()
            .init_resource::<RecordLatch>()
            .init_resource::<Demonstrations>()
            .init_resource::<CurveSettings>()
            .init_resource::<CurrentCurve>()
            .add_message::<DemoCommand>()
            .add_message::<PolylineCommand>()
            .add_message::<CurveCommand>()
            .add_observer(cancel_job)
            .add_systems(
                Update,
                (
                    session::record_keys.run_if(in_state(Step::Demonstrate)),
                    session::record,
                    session::demo_commands,
                    session::curve_commands,
                )
                    .chain()
                    .in_set(AppSystems::Probe),
            )
            .add_systems(OnExit(Step::Demonstrate), session::stop_recording)
            .add_systems(OnExit(Step::FollowCurve), session::stop_playback)
            .add_systems(
                Update,
                (
                    spawn_learning,
                    spawn_following,
                    poll_learning,
                    poll_following,
                    session::curve_bookkeeping,
                    session::play_followed,
                    session::curve_facts,
                )
                    .chain()
                    .in_set(AppSystems::Jobs),
            )
            .add_systems(
                Update,
                session::draw_curves
                    .in_set(AppSystems::Present)
                    .run_if(resource_exists::<GizmoConfigStore>),
            );
    }
}

fn spawn_learning(
    mut commands: Commands,
    requests: Query<
        (Entity, &LearnRequest),
        (
            Without<LearnJob>,
            Without<LearnedPath>,
            Without<CurveFailed>,
        ),
    >,
) {
    for (e, req) in &requests {
        let (demos, poly, settings) = (
            req.demos.clone(),
            req.polyline.clone(),
            req.settings.clone(),
        );
        let job = Job::spawn(move |control| learn(&demos, poly.as_deref(), &settings, control));
        commands
            .entity(e)
            .insert((LearnJob(job), JobProgress::default()));
    }
}

fn spawn_following(
    mut commands: Commands,
    requests: Query<
        (Entity, &LearnedPath, &FollowRequest),
        (
            Without<FollowJob>,
            Without<FollowedPath>,
            Without<CurveFailed>,
        ),
    >,
    robots: Query<&Robot>,
    volume: Option<Res<CfvVolume>>,
) {
    let Some(robot) = robots.iter().next() else {
        return;
    };
    let cfv = volume.map(|v| v.0.clone()).unwrap_or_default();
    for (e, learned, req) in &requests {
        let points: Vec<Vector3<f64>> = learned
            .curve
            .resample_arc_length(req.spacing)
            .iter()
            .map(|s| s.p)
            .collect();
        let (robot, cfv, req) = (robot.model.clone(), cfv.clone(), req.clone());
        let job_robot = robot.clone();
        let job = Job::spawn(move |control| {
            let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
            follow(
                &v,
                &points,
                &req.probe_tip,
                &req.curve_t_tool,
                &req.settings,
                control,
            )
        });
        commands.entity(e).insert((
            FollowJob {
                job,
                robot: job_robot,
            },
            JobProgress::default(),
        ));
    }
}

fn poll_learning(
    mut commands: Commands,
    mut jobs: Query<(Entity, &mut LearnJob, &mut JobProgress)>,
) {
    for (e, mut job, mut progress) in &mut jobs {
        progress.set_if_neq(JobProgress::of(&job.0));
        let Some(result) = job.0.poll() else {
            continue;
        };
        let mut ec = commands.entity(e);
        ec.remove::<LearnJob>();
        match result {
            Ok((curve, report)) => ec.insert(LearnedPath { curve, report }),
            Err(err) => ec.insert(CurveFailed::Learn(err)),
        };
    }
}

fn poll_following(
    mut commands: Commands,
    mut jobs: Query<(Entity, &LearnRequest, &mut FollowJob, &mut JobProgress)>,
) {
    for (e, req, mut job, mut progress) in &mut jobs {
        progress.set_if_neq(JobProgress::of(&job.job));
        let Some(result) = job.job.poll() else {
            continue;
        };
        let mut ec = commands.entity(e);
        ec.remove::<FollowJob>();
        match result {
            Ok(outcome) => {
                if let Some(tr) = Trajectory::new(&req.name, &job.robot, &outcome.t, &outcome.q) {
                    ec.insert(tr);
                }
                ec.insert(FollowedPath {
                    robot: job.robot.clone(),
                    outcome,
                })
            }
            Err(err) => ec.insert(CurveFailed::Follow(err)),
        };
    }
}

fn cancel_job(ev: On<CancelJob>, learn: Query<&LearnJob>, follow: Query<&FollowJob>) {
    if let Ok(j) = learn.get(ev.entity) {
        j.0.cancel();
    }
    if let Ok(j) = follow.get(ev.entity) {
        j.job.cancel();
    }
}
