//! The planner plugin: a [`PlanRequest`] entity becomes a job on the `AsyncComputeTaskPool`
//! (the robot and the CFV are copied into the task), its progress is copied into
//! [`JobProgress`] each frame, and when it finishes the entity gets a [`PlannedPath`] or a
//! [`PlanFailed`]. Triggering [`CancelJob`] on the entity, or removing its [`PlanJob`], stops the
//! search at its next iteration. All in `AppSystems::Jobs`.
//!
//! For the window's workflow (§3.3): [`Selection`] holds the start, intermediate and goal
//! configurations; [`SelectCommand`] takes the robot's current configuration for one of them
//! and accepts it only when it is valid (inside the limits and the CFV), saying why otherwise.
//! [`PlanCommand`] starts a plan of the selection with [`PlannerSettings`] (or cancels it); the
//! result becomes [`CurrentPlan`] and gets a playable [`Trajectory`].
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | [`Selection`], [`PlannerSettings`], [`CurrentPlan`] | resources | this plugin, on [`SelectCommand`], [`PlanCommand`], [`SetPlannerSettings`], [`RestoreTask`] |
//! | [`PlanJob`], [`PlannedPath`], [`PlanFailed`] | components | this plugin |
//! | [`PlanRequest`] | component | whoever asks (this plugin's commands, `rpar run`) |
//! | `rpar_schedule::Fact::Plan` | message | written here |

use bevy::prelude::*;
use rpar_cfv::CfvVolume;
use rpar_core::plan::{PlanError, TaskPlan, TaskSettings, plan_task};
use rpar_core::robot::{Joints, RobotModel};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_robot::{JointState, PlaybackCommand, Robot, Trajectory};
use rpar_schedule::{AppSystems, Fact, JobKind, Notice, Running, Step, cancel_jobs, poll_jobs};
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

/// Planning as a kind of job: the outcome becomes a [`PlannedPath`] with a playable
/// [`Trajectory`], or a [`PlanFailed`].
pub struct Planning;

impl JobKind for Planning {
    type Outcome = PlanResult;
    /// The task's name and the robot it is planned for.
    type Context = (String, RobotModel);

    fn write_back(
        ec: &mut bevy::ecs::system::EntityCommands,
        (name, robot): &Self::Context,
        outcome: PlanResult,
    ) {
        match outcome {
            Ok(plan) => {
                if let Some(tr) = Trajectory::new(name, robot, &plan.timed.t, &plan.timed.q) {
                    ec.insert(tr);
                }
                ec.insert(PlannedPath {
                    robot: robot.clone(),
                    plan,
                });
            }
            Err((leg, error)) => {
                ec.insert(PlanFailed { leg, error: *error });
            }
        }
    }
}

/// A running plan job.
pub type PlanJob = Running<Planning>;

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
        app.init_resource::<Selection>()
            .init_resource::<PlannerSettings>()
            .init_resource::<CurrentPlan>()
            .add_message::<SelectCommand>()
            .add_message::<PlanCommand>()
            .add_message::<SetPlannerSettings>()
            .add_message::<RestoreTask>()
            .configure_sets(
                Update,
                (
                    PlannerSystems::Poll.in_set(AppSystems::Jobs),
                    PlannerSystems::Present.in_set(AppSystems::Present),
                ),
            )
            .add_message::<Fact>()
            .add_observer(cancel_jobs::<Planning>)
            .add_systems(
                Update,
                (
                    restore,
                    recheck_on_new_mount,
                    select,
                    plan_commands,
                    spawn_jobs,
                    poll_jobs::<Planning>,
                    facts,
                )
                    .chain()
                    .in_set(PlannerSystems::Poll),
            )
            .add_systems(OnEnter(Step::Simulate), play_plan)
            .add_systems(OnExit(Step::Simulate), rpar_robot::playback::stop_playback)
            .add_systems(
                Update,
                draw_selection
                    .in_set(PlannerSystems::Present)
                    .run_if(resource_exists::<GizmoConfigStore>),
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
    // The CFV is copied for each new request only: copying it every frame (the grid and the
    // depth field with it) took a third of a core from the plans themselves.
    if requests.is_empty() {
        return;
    }
    let Some(robot) = robots.iter().next() else {
        return;
    };
    for (e, req) in &requests {
        let robot = robot.model.clone();
        let context = (req.name.clone(), robot.clone());
        let cfv = volume.as_ref().map(|v| v.0.clone()).unwrap_or_default();
        let configurations = req.configurations.clone();
        let settings = req.settings.clone();
        commands
            .entity(e)
            .insert(PlanJob::start(context, move |control| {
                let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
                plan_task(&robot, &v, &configurations, &settings, control)
            }));
    }
}

/// Which configuration of the task a selection is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Where the path starts.
    Start,
    /// A configuration the path passes through, in order.
    Intermediate,
    /// Where the path ends.
    Goal,
}

/// The configurations the user selected (rad).
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct Selection {
    /// The start.
    pub start: Option<Joints>,
    /// Intermediate configurations, in order.
    pub intermediates: Vec<Joints>,
    /// The goal.
    pub goal: Option<Joints>,
    /// Why the last selection was refused, or what it took.
    pub message: Option<Notice>,
}

impl Selection {
    /// Start, intermediates and goal, when both ends are set.
    pub fn configurations(&self) -> Option<Vec<Joints>> {
        let (s, g) = (self.start?, self.goal?);
        let mut out = vec![s];
        out.extend(self.intermediates.iter().copied());
        out.push(g);
        Some(out)
    }

    /// How many are selected.
    pub fn count(&self) -> usize {
        self.start.is_some() as usize + self.intermediates.len() + self.goal.is_some() as usize
    }
}

/// Change the selection.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub enum SelectCommand {
    /// Take the robot's current configuration for this role, if it is valid.
    TakeCurrent(Role),
    /// Take these joints for this role, if they are valid.
    Take(Role, Joints),
    /// Remove the intermediate configuration at this index.
    RemoveIntermediate(usize),
    /// Forget every selection.
    Clear,
}

/// The planner settings the panel edits.
#[derive(Resource, Debug, Clone, Default)]
pub struct PlannerSettings(pub TaskSettings);

/// Start or stop planning the selection.
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanCommand {
    /// Plan the selection with the settings (replacing the current plan).
    Start,
    /// Cancel the running plan.
    Cancel,
}

/// Use these planner settings (the panel's edits).
#[derive(Message, Debug, Clone)]
pub struct SetPlannerSettings(pub TaskSettings);

/// Replace the task: its configurations, settings and an already planned path (a scene or a
/// saved session being opened). The current plan goes.
#[derive(Message, Debug, Clone, Default)]
pub struct RestoreTask {
    /// Start, intermediates and goal (rad); `None` clears the selection.
    pub configurations: Option<Vec<Joints>>,
    /// Planner settings; `None` keeps the current ones.
    pub settings: Option<TaskSettings>,
    /// A planned path to load: times (s) and joints (rad).
    pub path: Option<(Vec<f64>, Vec<Joints>)>,
}

/// The planner plugin's systems, each inside its `AppSystems` phase.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlannerSystems {
    /// Restores, selection, plan commands, job start and poll (in `AppSystems::Jobs`).
    Poll,
    /// The selected configurations' gizmos (in `AppSystems::Present`).
    Present,
}

/// The plan of the selection: its entity (running, planned or failed).
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq)]
pub struct CurrentPlan(pub Option<Entity>);

/// Applies [`SetPlannerSettings`] and [`RestoreTask`].
fn restore(
    mut commands: Commands,
    mut set: MessageReader<SetPlannerSettings>,
    mut restores: MessageReader<RestoreTask>,
    mut selection: ResMut<Selection>,
    mut settings: ResMut<PlannerSettings>,
    mut current: ResMut<CurrentPlan>,
    robots: Query<&Robot>,
) {
    for s in set.read() {
        settings.0 = s.0.clone();
    }
    for r in restores.read() {
        let mut s = Selection::default();
        if let Some(qs) = r.configurations.as_ref().filter(|qs| qs.len() >= 2) {
            s.start = qs.first().copied();
            s.goal = qs.last().copied();
            s.intermediates = qs[1..qs.len() - 1].to_vec();
        }
        *selection = s;
        if let Some(t) = &r.settings {
            settings.0 = t.clone();
        }
        if let Some(old) = current.0.take() {
            commands.entity(old).try_despawn();
        }
        if let (Some((t, q)), Some(robot)) = (&r.path, robots.iter().next())
            && let Some(tr) = Trajectory::new("task", &robot.model, t, q)
        {
            current.0 = Some(commands.spawn((Name::new("plan (loaded)"), tr)).id());
        }
    }
}

/// When the robot moves to a new mount (a registration accepted), every selected
/// configuration and the current plan are checked again against the CFV, and the selection's
/// message says which no longer holds.
fn recheck_on_new_mount(
    mut last: Local<Option<rpar_core::Pose>>,
    mut selection: ResMut<Selection>,
    robots: Query<&Robot>,
    volume: Option<Res<CfvVolume>>,
    current: Res<CurrentPlan>,
    paths: Query<&Trajectory>,
) {
    let Some(robot) = robots.iter().next() else {
        return;
    };
    let mount = robot.model.mount;
    let moved = last.is_some_and(|m| m != mount);
    *last = Some(mount);
    let Some(cfv) = volume.as_deref().filter(|v| moved && !v.0.is_empty()) else {
        return;
    };
    let v = Validator::new(&robot.model, &cfv.0, &[], CheckSettings::default());
    let mut lost = Vec::new();
    let named = [("start", selection.start), ("goal", selection.goal)];
    for (name, q) in named.into_iter().filter_map(|(n, q)| q.map(|q| (n, q))) {
        if let Err(e) = v.check(&q) {
            lost.push(format!("the {name} ({e})"));
        }
    }
    for (i, q) in selection.intermediates.iter().enumerate() {
        if let Err(e) = v.check(q) {
            lost.push(format!("intermediate {} ({e})", i + 1));
        }
    }
    if let Some(tr) = current.0.and_then(|e| paths.get(e).ok())
        && tr
            .q
            .windows(2)
            .any(|w| v.check_segment(&w[0], &w[1]).is_err())
    {
        lost.push("the planned path (plan again)".into());
    }
    selection.message = Some(if lost.is_empty() {
        Notice::done(
            "on the new mount every selected configuration and the plan are still inside the CFV",
        )
    } else {
        Notice::Failed(format!(
            "on the new mount these are no longer inside the CFV: {}",
            lost.join("; ")
        ))
    });
}

fn select(
    mut requests: MessageReader<SelectCommand>,
    mut selection: ResMut<Selection>,
    robots: Query<(&Robot, &JointState)>,
    volume: Option<Res<CfvVolume>>,
) {
    for req in requests.read() {
        let (role, q) = match *req {
            SelectCommand::Clear => {
                *selection = Selection::default();
                continue;
            }
            SelectCommand::RemoveIntermediate(i) => {
                if i < selection.intermediates.len() {
                    selection.intermediates.remove(i);
                }
                continue;
            }
            SelectCommand::TakeCurrent(role) => match robots.iter().next() {
                Some((_, j)) => (role, j.q),
                None => {
                    selection.message = Some(Notice::Failed("there is no robot".into()));
                    continue;
                }
            },
            SelectCommand::Take(role, q) => (role, q),
        };
        let Some((robot, _)) = robots.iter().next() else {
            selection.message = Some(Notice::Failed("there is no robot".into()));
            continue;
        };
        let verdict = match volume.as_deref() {
            None => Err("there is no CFV: paint one first".to_string()),
            Some(v) if v.0.is_empty() => Err("the CFV is empty: paint one first".to_string()),
            Some(v) => Validator::new(&robot.model, &v.0, &[], CheckSettings::default())
                .check(&q)
                .map_err(|e| format!("not valid: {e}")),
        };
        let name = match role {
            Role::Start => "start",
            Role::Intermediate => "intermediate",
            Role::Goal => "goal",
        };
        match verdict {
            Err(why) => selection.message = Some(Notice::Failed(format!("{name} refused: {why}"))),
            Ok(()) => {
                match role {
                    Role::Start => selection.start = Some(q),
                    Role::Intermediate => selection.intermediates.push(q),
                    Role::Goal => selection.goal = Some(q),
                }
                // Every joint of the arm, six or seven.
                let deg: Vec<String> = q.iter().map(|x| format!("{:.1}", x.to_degrees())).collect();
                selection.message =
                    Some(Notice::Done(format!("{name} set: [{}]°", deg.join(", "))));
            }
        }
    }
}

fn plan_commands(
    mut commands: Commands,
    mut requests: MessageReader<PlanCommand>,
    mut selection: ResMut<Selection>,
    settings: Res<PlannerSettings>,
    mut current: ResMut<CurrentPlan>,
    jobs: Query<(), With<PlanJob>>,
) {
    for req in requests.read() {
        match req {
            PlanCommand::Cancel => {
                if let Some(e) = current.0.filter(|e| jobs.contains(*e)) {
                    commands.trigger(CancelJob { entity: e });
                }
            }
            PlanCommand::Start => {
                let Some(configurations) = selection.configurations() else {
                    selection.message =
                        Some(Notice::Failed("select a start and a goal first".into()));
                    continue;
                };
                if let Err(e) = settings.0.check() {
                    selection.message = Some(Notice::Failed(format!("planner settings: {e}")));
                    continue;
                }
                if let Some(old) = current.0.take() {
                    commands.entity(old).try_despawn();
                }
                let e = commands
                    .spawn((
                        Name::new("plan"),
                        PlanRequest {
                            name: "task".into(),
                            configurations,
                            settings: settings.0.clone(),
                        },
                    ))
                    .id();
                current.0 = Some(e);
            }
        }
    }
}

fn facts(
    selection: Res<Selection>,
    current: Res<CurrentPlan>,
    states: Query<(Has<PlanJob>, Has<PlannedPath>, Has<Trajectory>)>,
    mut last: Local<Option<Fact>>,
    mut out: MessageWriter<Fact>,
) {
    let (running, planned, loaded) = current
        .0
        .and_then(|e| states.get(e).ok())
        .unwrap_or((false, false, false));
    let fact = Fact::Plan {
        configurations: selection.count(),
        has_goal: selection.configurations().is_some(),
        planned: planned || loaded,
        planning: running,
    };
    if *last != Some(fact) {
        *last = Some(fact);
        out.write(fact);
    }
}

/// The selected configurations' tool frames: start green, intermediates yellow, goal red,
/// joined in order.
fn draw_selection(mut gizmos: Gizmos, selection: Res<Selection>, robots: Query<&Robot>) {
    let Some(robot) = robots.iter().next() else {
        return;
    };
    let mut list: Vec<(Joints, Color)> = Vec::new();
    if let Some(q) = selection.start {
        list.push((q, Color::srgb(0.2, 0.9, 0.3)));
    }
    for q in &selection.intermediates {
        list.push((*q, Color::srgb(1.0, 0.85, 0.1)));
    }
    if let Some(q) = selection.goal {
        list.push((q, Color::srgb(1.0, 0.3, 0.25)));
    }
    let mut points = Vec::new();
    for (q, c) in &list {
        let tf = rpar_schedule::convert::transform_from_pose(&robot.model.fk(q));
        gizmos.axes(tf, 0.05);
        gizmos.sphere(Isometry3d::from_translation(tf.translation), 0.015, *c);
        points.push(tf.translation);
    }
    gizmos.linestrip(points, Color::srgba(1.0, 1.0, 1.0, 0.5));
}

/// Entering the simulate step plays the current plan.
fn play_plan(
    current: Res<CurrentPlan>,
    paths: Query<(), With<Trajectory>>,
    mut play: MessageWriter<PlaybackCommand>,
) {
    if let Some(e) = current.0.filter(|e| paths.contains(*e)) {
        play.write(PlaybackCommand::Play(e));
    }
}
