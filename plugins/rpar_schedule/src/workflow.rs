//! The workflow of the paper's two methodologies as Bevy `States`: Fig. 7 (Class I:
//! familiarise, paint the CFV, select configurations, plan, simulate) and Fig. 10 (Class II:
//! demonstrate, learn the curve, familiarise, paint the CFV, set the orientation, follow and
//! simulate). [`Navigate`] messages move between steps; a step's entry requirements are checked
//! against [`WorkflowFacts`], which the plugins keep up to date, and a refused move says why in
//! [`Workflow::message`].

use crate::Notice;
use bevy::prelude::*;

/// A step of a methodology.
#[derive(States, Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize)]
pub enum Step {
    /// Move the robot with the probe, sliders or jogging to learn its reach.
    #[default]
    Familiarise,
    /// Paint the collision-free volume with the probe sphere (§3.2).
    PaintCfv,
    /// Pick start, intermediate and goal configurations (§3.3).
    SelectConfigurations,
    /// Run the path search (§3.3).
    Plan,
    /// Play the path back over the camera image and evaluate it.
    Simulate,
    /// Trace the curve several times with the probe tip (§4.2).
    Demonstrate,
    /// Learn the curve with the Bayesian network (§4.2).
    LearnCurve,
    /// Set the tool frame at the start of the curve (§4.3, Fig. 13).
    SetOrientation,
    /// Follow the curve, check it against the CFV, play it back (§4.3).
    FollowCurve,
}

impl Step {
    /// A short title.
    pub fn title(self) -> &'static str {
        match self {
            Self::Familiarise => "Familiarise",
            Self::PaintCfv => "Paint the CFV",
            Self::SelectConfigurations => "Select configurations",
            Self::Plan => "Plan",
            Self::Simulate => "Simulate",
            Self::Demonstrate => "Demonstrate",
            Self::LearnCurve => "Learn the curve",
            Self::SetOrientation => "Set the orientation",
            Self::FollowCurve => "Follow and simulate",
        }
    }

    /// Every step.
    pub const ALL: [Step; 9] = [
        Self::Familiarise,
        Self::PaintCfv,
        Self::SelectConfigurations,
        Self::Plan,
        Self::Simulate,
        Self::Demonstrate,
        Self::LearnCurve,
        Self::SetOrientation,
        Self::FollowCurve,
    ];

    /// Its name in files and on the command line (`paint_cfv`, …), from the scene format.
    pub fn key(self) -> &'static str {
        // The variants are declared in the order of `ALL` and of the scene format's keys.
        rpar_scene::STEP_KEYS[self as usize]
    }

    /// The step named `key`.
    pub fn from_key(key: &str) -> Option<Step> {
        Self::ALL.into_iter().find(|s| s.key() == key)
    }
}

/// Which of the paper's methodologies the user follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize)]
pub enum Methodology {
    /// Class I (Fig. 7): pick-and-place, spot welding.
    #[default]
    ClassI,
    /// Class II (Fig. 10): following a curve, arc welding.
    ClassII,
}

impl Methodology {
    /// Its steps in order.
    pub fn steps(self) -> &'static [Step] {
        match self {
            Self::ClassI => &[
                Step::Familiarise,
                Step::PaintCfv,
                Step::SelectConfigurations,
                Step::Plan,
                Step::Simulate,
            ],
            Self::ClassII => &[
                Step::Demonstrate,
                Step::LearnCurve,
                Step::Familiarise,
                Step::PaintCfv,
                Step::SetOrientation,
                Step::FollowCurve,
            ],
        }
    }

    /// A title.
    pub fn title(self) -> &'static str {
        match self {
            Self::ClassI => "Class I: plan between poses (Fig. 7)",
            Self::ClassII => "Class II: follow a curve (Fig. 10)",
        }
    }
}

/// What the session has so far, assembled by the workflow plugin from the [`Fact`] messages the
/// other plugins send; the entry requirements of the steps are read from it.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct WorkflowFacts {
    /// Spheres in the CFV.
    pub spheres: usize,
    /// Configurations selected (start, intermediates, goal).
    pub configurations: usize,
    /// A goal is selected after the start.
    pub has_goal: bool,
    /// A planned path exists.
    pub planned: bool,
    /// Accepted demonstrations.
    pub demos: usize,
    /// A learned curve exists.
    pub learned: bool,
    /// The start orientation is set.
    pub oriented: bool,
    /// A followed path exists.
    pub followed: bool,
    /// A plan job is running.
    pub planning: bool,
    /// A learn or follow job is running.
    pub curving: bool,
}

/// What a plugin reports about its part of the session, when it changes.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub enum Fact {
    /// From the CFV plugin.
    Volume {
        /// Spheres in the CFV.
        spheres: usize,
    },
    /// From the planner plugin.
    Plan {
        /// Configurations selected.
        configurations: usize,
        /// A goal is selected after the start.
        has_goal: bool,
        /// A planned path exists.
        planned: bool,
        /// A plan job is running.
        planning: bool,
    },
    /// From the curves plugin.
    Curve {
        /// Accepted demonstrations.
        demos: usize,
        /// A learned curve exists.
        learned: bool,
        /// The start orientation is set.
        oriented: bool,
        /// A followed path exists.
        followed: bool,
        /// A learn or follow job is running.
        curving: bool,
    },
}

impl WorkflowFacts {
    /// With `fact` taken in.
    pub fn with(&self, fact: Fact) -> Self {
        let mut f = self.clone();
        match fact {
            Fact::Volume { spheres } => f.spheres = spheres,
            Fact::Plan {
                configurations,
                has_goal,
                planned,
                planning,
            } => {
                f.configurations = configurations;
                f.has_goal = has_goal;
                f.planned = planned;
                f.planning = planning;
            }
            Fact::Curve {
                demos,
                learned,
                oriented,
                followed,
                curving,
            } => {
                f.demos = demos;
                f.learned = learned;
                f.oriented = oriented;
                f.followed = followed;
                f.curving = curving;
            }
        }
        f
    }

    /// A job is running.
    pub fn busy(&self) -> bool {
        self.planning || self.curving
    }

    /// Why `step` cannot be entered yet, or `None` when it can.
    pub fn missing(&self, step: Step) -> Option<String> {
        match step {
            Step::Familiarise | Step::PaintCfv | Step::Demonstrate => None,
            Step::SelectConfigurations if self.spheres == 0 => {
                Some("paint the CFV first: a configuration is valid only inside it".into())
            }
            Step::Plan if !self.has_goal => Some(format!(
                "select a start and a goal configuration ({} selected)",
                self.configurations
            )),
            Step::Simulate if !self.planned => Some("plan a path first".into()),
            Step::LearnCurve if self.demos < 2 => Some(format!(
                "accept at least two demonstrations ({} so far)",
                self.demos
            )),
            Step::SetOrientation if !self.learned => Some("learn the curve first".into()),
            Step::SetOrientation if self.spheres == 0 => {
                Some("paint the CFV around the curve first".into())
            }
            Step::FollowCurve if !self.oriented => {
                Some("set the start orientation with the probe first".into())
            }
            _ => None,
        }
    }

    /// Whether the work of `step` is done (for the checklist).
    pub fn done(&self, step: Step) -> bool {
        match step {
            Step::Familiarise => true,
            Step::PaintCfv => self.spheres > 0,
            Step::SelectConfigurations => self.has_goal,
            Step::Plan | Step::Simulate => self.planned,
            Step::Demonstrate => self.demos >= 2,
            Step::LearnCurve => self.learned,
            Step::SetOrientation => self.oriented,
            Step::FollowCurve => self.followed,
        }
    }
}

/// Where the user is in the workflow, and the last refusal.
#[derive(Resource, Debug, Clone, Default)]
pub struct Workflow {
    /// The methodology followed.
    pub methodology: Methodology,
    /// Why the last move was refused.
    pub message: Option<String>,
}

/// A request to move in the workflow.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub enum Navigate {
    /// The next step of the methodology.
    Next,
    /// The previous step (always allowed).
    Back,
    /// A given step (allowed when its requirements are met, or when it is earlier).
    Goto(Step),
    /// Switch methodology, starting at its first step.
    Follow(Methodology),
    /// Resume a saved session: this methodology at this step, whatever the facts say.
    Resume(Methodology, Step),
}

/// The workflow plugin: the [`Step`] state, [`Workflow`], [`WorkflowFacts`] and navigation.
/// Needs `StatesPlugin`.
pub struct WorkflowPlugin;

impl Plugin for WorkflowPlugin {
    fn build(&self, app: &mut App) {
        app.init_state::<Step>()
            .init_resource::<Workflow>()
            .init_resource::<WorkflowFacts>()
            .init_resource::<SessionStatus>()
            .add_message::<Navigate>()
            .add_message::<Fact>()
            .add_message::<SessionCommand>()
            .add_message::<SessionOutcome>()
            .configure_sets(
                Update,
                WorkflowSystems::Navigate.in_set(crate::AppSystems::Present),
            )
            .add_systems(
                Update,
                (take_facts, take_session_outcomes, navigate)
                    .chain()
                    .in_set(WorkflowSystems::Navigate),
            );
    }
}

/// The workflow plugin's systems, inside `AppSystems::Present`.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WorkflowSystems {
    /// Take the plugins' facts in, then move between steps.
    Navigate,
}

fn take_facts(mut facts: MessageReader<Fact>, mut current: ResMut<WorkflowFacts>) {
    for f in facts.read() {
        let new = current.with(*f);
        current.set_if_neq(new);
    }
}

fn take_session_outcomes(
    mut outcomes: MessageReader<SessionOutcome>,
    mut status: ResMut<SessionStatus>,
) {
    if let Some(o) = outcomes.read().last() {
        status.message = Some(o.0.clone());
    }
}

fn navigate(
    mut requests: MessageReader<Navigate>,
    mut workflow: ResMut<Workflow>,
    facts: Res<WorkflowFacts>,
    step: Res<State<Step>>,
    mut next: ResMut<NextState<Step>>,
) {
    let mut current = *step.get();
    for req in requests.read() {
        let steps = workflow.methodology.steps();
        let at = steps.iter().position(|s| *s == current);
        let target = match *req {
            Navigate::Follow(m) => {
                workflow.methodology = m;
                workflow.message = None;
                current = m.steps()[0];
                next.set(current);
                continue;
            }
            Navigate::Resume(m, s) => {
                workflow.methodology = m;
                workflow.message = None;
                current = s;
                next.set(current);
                continue;
            }
            Navigate::Back => match at {
                Some(i) if i > 0 => steps[i - 1],
                _ => continue,
            },
            Navigate::Next => match at {
                Some(i) if i + 1 < steps.len() => steps[i + 1],
                _ => continue,
            },
            Navigate::Goto(s) => s,
        };
        let target_at = steps.iter().position(|s| *s == target);
        let backwards = matches!((at, target_at), (Some(a), Some(b)) if b <= a);
        if !backwards {
            if facts.busy() {
                workflow.message = Some("wait for the running job, or cancel it".into());
                continue;
            }
            if let Some(why) = facts.missing(target) {
                workflow.message = Some(format!("{}: {why}", target.title()));
                continue;
            }
        }
        workflow.message = None;
        current = target;
        next.set(current);
    }
}

/// Save or load the whole session (CFV, selections, demonstrations, curves, paths) as a scene
/// file, or export the played path as robot programs. Written by the panels, carried out by the
/// app, which knows the scene format.
#[derive(Message, Debug, Clone, PartialEq)]
pub enum SessionCommand {
    /// Save the session as a scene file at this path (atomically, with its sphere file beside it).
    Save(std::path::PathBuf),
    /// Load a session scene file.
    Load(std::path::PathBuf),
    /// Write the loaded path as CSV, JSON, RAPID and KRL into this folder.
    Export(std::path::PathBuf),
}

/// How a [`SessionCommand`] went, sent by the app that carried it out: Ok with what was written
/// or read, Err with what went wrong.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct SessionOutcome(pub Notice);

/// The outcome of the last [`SessionCommand`], kept by the workflow plugin.
#[derive(Resource, Debug, Clone, Default)]
pub struct SessionStatus {
    /// Ok: what was written or read; Err: what went wrong.
    pub message: Option<Notice>,
}
