//! The curves plugin (Class II, §4): a [`LearnRequest`] (the traced demonstrations, optionally
//! the picked polyline) becomes a learning job on the async compute pool that ends in a
//! [`LearnedPath`] (the Bayesian network's curve and its report) or a [`CurveFailed`]; a
//! [`FollowRequest`] on an entity with a learned curve becomes a following job (start frame from
//! the probe tip, frames carried along, IK at every sample, the CFV checked along the whole
//! curve) that ends in a [`FollowedPath`] (with a playable [`Trajectory`]) or a
//! [`CurveFailed`]. All in `AppSystems::Jobs`. The window's recording, picking and drawing are
//! in [`session`].
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | [`Demonstrations`], [`CurveSettings`], [`CurrentCurve`] | resources | this plugin, on [`DemoCommand`], [`PolylineCommand`], [`CurveCommand`], [`SetCurveSettings`], [`RestoreCurves`] |
//! | [`DemoTrace`], [`LearnJob`], [`FollowJob`], [`LearnedPath`], [`FollowedPath`], [`CurveFailed`], [`CurveGeometry`], [`LearnHistory`] | components | this plugin |
//! | [`LearnRequest`], [`FollowRequest`] | components | whoever asks (this plugin's commands, `rpar run`) |
//! | `rpar_schedule::Fact::Curve` | message | written here |

pub mod session;

pub use session::{
    CurrentCurve, CurveCommand, CurveGeometry, CurveSettings, DemoCommand, DemoTrace,
    Demonstrations, LearnHistory, PolylineCommand, RestoreCurves, SetCurveSettings,
};

use bevy::ecs::system::EntityCommands;
use bevy::prelude::*;
use nalgebra::Vector3;
use rpar_cfv::CfvVolume;
use rpar_core::curve::{CurveError, Demo, LearnReport, LearnSettings, LearnedCurve, learn};
use rpar_core::follow::{FollowError, FollowOutcome, FollowSettings, follow};
use rpar_core::pose::Pose;
use rpar_core::robot::RobotModel;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_robot::{Robot, Trajectory};
use rpar_schedule::{AppSystems, Fact, JobKind, Running, Step, cancel_jobs, poll_jobs};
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

/// Learning as a kind of job: the outcome becomes a [`LearnedPath`] or a [`CurveFailed`].
pub struct Learning;

impl JobKind for Learning {
    type Outcome = Result<(LearnedCurve, LearnReport), CurveError>;
    type Context = ();

    fn write_back(ec: &mut EntityCommands, _: &(), outcome: Self::Outcome) {
        match outcome {
            Ok((curve, report)) => ec.insert(LearnedPath { curve, report }),
            Err(err) => ec.insert(CurveFailed::Learn(err)),
        };
    }
}

/// Following as a kind of job: the outcome becomes a [`FollowedPath`] with a playable
/// [`Trajectory`], or a [`CurveFailed`].
pub struct Following;

impl JobKind for Following {
    type Outcome = Result<FollowOutcome, FollowError>;
    /// The curve's name and the robot that follows it.
    type Context = (String, RobotModel);

    fn write_back(ec: &mut EntityCommands, (name, robot): &Self::Context, outcome: Self::Outcome) {
        match outcome {
            Ok(outcome) => {
                if let Some(tr) = Trajectory::new(name, robot, &outcome.t, &outcome.q) {
                    ec.insert(tr);
                }
                ec.insert(FollowedPath {
                    robot: robot.clone(),
                    outcome,
                })
            }
            Err(err) => ec.insert(CurveFailed::Follow(err)),
        };
    }
}

impl FollowRequest {
    /// Following from the start frame the probe tip `probe_tip` sets, with the panel's (or a
    /// scene's) settings; the tool frame defaults to the robot's.
    pub fn from_settings(
        probe_tip: Vector3<f64>,
        settings: &CurveSettings,
        robot: &RobotModel,
    ) -> Self {
        Self {
            probe_tip,
            curve_t_tool: settings
                .curve_t_tool
                .unwrap_or_else(|| rpar_core::follow::default_curve_t_tool(robot)),
            spacing: settings.spacing,
            settings: settings.follow.clone(),
        }
    }
}

/// A learning job.
pub type LearnJob = Running<Learning>;

/// A following job.
pub type FollowJob = Running<Following>;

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

/// The curves plugin's systems, each inside its `AppSystems` phase.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CurvesSystems {
    /// Restores, recording, demonstration and curve commands (in `AppSystems::Probe`).
    Record,
    /// Learning and following jobs, their bookkeeping and playback (in `AppSystems::Jobs`).
    Jobs,
    /// The curves' gizmos (in `AppSystems::Present`).
    Present,
}

/// The curves plugin.
pub struct CurvesPlugin;

impl Plugin for CurvesPlugin {
    fn build(&self, app: &mut App) {
        app.configure_sets(
            Update,
            (
                CurvesSystems::Record.in_set(AppSystems::Probe),
                CurvesSystems::Jobs.in_set(AppSystems::Jobs),
                CurvesSystems::Present.in_set(AppSystems::Present),
            ),
        )
        .init_resource::<Demonstrations>()
        .init_resource::<CurveSettings>()
        .init_resource::<CurrentCurve>()
        .add_message::<DemoCommand>()
        .add_message::<PolylineCommand>()
        .add_message::<CurveCommand>()
        .add_message::<SetCurveSettings>()
        .add_message::<RestoreCurves>()
        .add_message::<Fact>()
        .add_observer(cancel_jobs::<Learning>)
        .add_observer(cancel_jobs::<Following>)
        .add_systems(
            Update,
            (
                session::restore,
                session::record,
                session::demo_commands,
                session::curve_commands,
            )
                .chain()
                .in_set(CurvesSystems::Record),
        )
        .add_systems(
            OnExit(Step::FollowCurve),
            rpar_robot::playback::stop_playback,
        )
        .add_systems(
            Update,
            (
                spawn_learning,
                spawn_following,
                poll_jobs::<Learning>,
                poll_jobs::<Following>,
                session::curve_bookkeeping,
                session::play_followed,
                session::curve_facts,
            )
                .chain()
                .in_set(CurvesSystems::Jobs),
        )
        .add_systems(
            Update,
            session::draw_curves
                .in_set(CurvesSystems::Present)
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
        commands
            .entity(e)
            .insert(LearnJob::start((), move |control| {
                learn(&demos, poly.as_deref(), &settings, control)
            }));
    }
}

fn spawn_following(
    mut commands: Commands,
    requests: Query<
        (Entity, &LearnRequest, &LearnedPath, &FollowRequest),
        (
            Without<FollowJob>,
            Without<FollowedPath>,
            Without<CurveFailed>,
        ),
    >,
    robots: Query<&Robot>,
    volume: Option<Res<CfvVolume>>,
) {
    // The CFV is copied for each new request only, not every frame.
    if requests.is_empty() {
        return;
    }
    let Some(robot) = robots.iter().next() else {
        return;
    };
    for (e, learn_req, learned, req) in &requests {
        let cfv = volume.as_ref().map(|v| v.0.clone()).unwrap_or_default();
        let points: Vec<Vector3<f64>> = learned
            .curve
            .resample_arc_length(req.spacing)
            .iter()
            .map(|s| s.p)
            .collect();
        let (robot, req) = (robot.model.clone(), req.clone());
        let context = (learn_req.name.clone(), robot.clone());
        commands
            .entity(e)
            .insert(FollowJob::start(context, move |control| {
                let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
                follow(
                    &v,
                    &points,
                    &req.probe_tip,
                    &req.curve_t_tool,
                    &req.settings,
                    control,
                )
            }));
    }
}
