//! Class I path generation (§3.3): planners behind one trait — the paper's beam search and
//! RRT-Connect — with the same validity and swept segment checks, sequential tasks through
//! intermediate goals, shortening and smoothing, and time parameterisation.

mod beam;
mod both_ends;
mod checker;
mod guide;
mod post;
mod rrt;
mod task;
mod timing;

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::dynamics::{Effort, path_effort, segment_effort};
use crate::job::JobControl;
use crate::robot::{Joints, MAX_DOF, MIN_DOF, RobotModel};
use crate::validity::{Invalid, Validator};

pub use beam::{AUTO_COARSE_MAX, BeamSearch, Neighbourhood, auto_coarse};
pub use checker::{MAX_THREADS, THREADS_VAR, ThreadsVarError, default_threads, threads_from_var};
pub use guide::{GUIDE_WEIGHT, Guide};
pub use post::{refine, shortcut, smooth};
pub use rrt::RrtConnect;
pub use task::{
    OTHER_SEARCH_MIN_ITERATIONS, OTHER_SEARCHES_MAX_FIRST_ITERATIONS, PlannerChoice, Search,
    SearchTried, TaskPlan, TaskSettings, TriedPath, fewest_waypoints, plan_task,
};
pub use timing::{Profile, TimedPath, min_duration, path_duration, time_parameterise};

/// The cost of a straight joint-space segment; the beam search keeps the cheaper of two paths
/// that meet.
pub trait PathCost: Sync {
    /// Cost of moving from `a` to `b`: never negative (the beam search skips the cost of a
    /// move to a point already reached at no more than the move's start's cost).
    fn segment(&self, robot: &RobotModel, a: &Joints, b: &Joints) -> f64;
}

/// The paper's cost: the gravity effort `Σ_j |τ_g,j(q̄)·Δq_j|` (J) of the segment.
#[derive(Clone, Copy, Debug, Default)]
pub struct GravityEffort;

impl PathCost for GravityEffort {
    fn segment(&self, robot: &RobotModel, a: &Joints, b: &Joints) -> f64 {
        segment_effort(robot, a, b)
    }
}

/// Euclidean joint distance (rad), for comparison.
#[derive(Clone, Copy, Debug, Default)]
pub struct JointDistance;

impl PathCost for JointDistance {
    fn segment(&self, _robot: &RobotModel, a: &Joints, b: &Joints) -> f64 {
        (b - a).norm()
    }
}

/// Limits on a planning run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PlanLimits {
    /// Maximum iterations.
    pub max_iterations: usize,
    /// Maximum wall-clock time.
    pub max_time: Duration,
}

impl Default for PlanLimits {
    fn default() -> Self {
        Self {
            max_iterations: 20_000,
            max_time: Duration::from_secs(30),
        }
    }
}

/// One planning problem: a validator (robot + CFV + parts), start and goal.
pub struct PlanProblem<'a> {
    /// Validity of configurations and segments.
    pub validator: &'a Validator<'a>,
    /// Start configuration.
    pub start: Joints,
    /// Goal configuration.
    pub goal: Joints,
    /// Limits.
    pub limits: PlanLimits,
    /// The path cost.
    pub cost: &'a dyn PathCost,
}

/// Numbers every planner reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PlanStats {
    /// The planner's name.
    pub planner: &'static str,
    /// Beam search: which search ran, `paper` (§3.3 exactly), `plain` (at `ε`, going on from the
    /// frontier when the beam dies), `coarse_to_fine`, `coarse` (the coarse path kept, as rpar's
    /// full default does: `BeamSearch::fine`), or `coarse_to_fine_fell_back` (the coarse stage
    /// found nothing and the plain search ran); empty for other planners.
    pub search: &'static str,
    /// Beam search: the coarse factor `C` the search ran at (1: none).
    pub coarse: u32,
    /// The threads that checked candidates (beam search: its thread count, see
    /// `BeamSearch::threads`; RRT-Connect: 1).
    pub threads: usize,
    /// [`plan_task`] with the coarse factor left to rpar: every search whose path was planned
    /// and post-processed for the leg, in the order they ran, the one kept marked (empty: this
    /// search alone, or outside `plan_task`). `planning_ms` then counts them all.
    pub tried: Vec<SearchTried>,
    /// Beam search: whether this path's search ranked by the CFV's guide ([`Guide`]).
    pub guided: bool,
    /// Iterations run.
    pub iterations: usize,
    /// Nodes expanded (beam: nodes whose neighbourhood was built; RRT: extensions tried).
    pub expanded: usize,
    /// Configurations checked for validity (nodes and segment samples).
    pub validity_checks: u64,
    /// Wall-clock planning time (ms).
    pub planning_ms: f64,
    /// Beam search: iterations whose candidates came from the frontier because every path had
    /// died (see `BeamSearch::backtrack`); 0 when the paper's search ran through.
    pub refills: usize,
    /// The default search: whether the search from the goal back found this path (see
    /// `both_ends`). `validity_checks` and `planning_ms` then count both searches.
    pub from_goal: bool,
}

/// A found path.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanOutcome {
    /// Waypoints from start to goal, every consecutive pair joined by a valid straight segment.
    pub waypoints: Vec<Joints>,
    /// Statistics.
    pub stats: PlanStats,
    /// Path cost under the problem's cost function.
    pub cost: f64,
    /// Gravity effort of the path.
    pub effort: Effort,
    /// Joint-space length `Σ |Δq|` (rad).
    pub joint_path_length: f64,
}

/// Why planning failed. Every variant that searched carries the closest approach reached.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "status", rename_all = "snake_case")]
#[non_exhaustive]
pub enum PlanError {
    /// The start configuration is not valid.
    #[error("the start configuration is invalid: {reason}")]
    StartInvalid {
        /// Why.
        reason: Invalid,
    },
    /// The goal configuration is not valid.
    #[error("the goal configuration is invalid: {reason}")]
    GoalInvalid {
        /// Why.
        reason: Invalid,
    },
    /// Every path in the beam ran out of valid, unvisited neighbours (and, when the search went
    /// on from the frontier, so did every node it kept).
    #[error("{}", exhausted_message(closest, *searched_all))]
    BeamExhausted {
        /// The closest approach.
        closest: Closest,
        /// Statistics.
        stats: Box<PlanStats>,
        /// Whether the search went on from the frontier until nothing was left: then no lattice
        /// path at this `ε` joins the start to the goal inside the CFV.
        searched_all: bool,
    },
    /// The iteration limit was hit.
    #[error("iteration limit reached; closest approach {:.4} rad from the goal ({LIMIT_ADVICE})", closest.distance)]
    IterationLimit {
        /// The closest approach.
        closest: Closest,
        /// Statistics.
        stats: Box<PlanStats>,
    },
    /// The time limit was hit.
    #[error("time limit reached; closest approach {:.4} rad from the goal ({LIMIT_ADVICE})", closest.distance)]
    TimeLimit {
        /// The closest approach.
        closest: Closest,
        /// Statistics.
        stats: Box<PlanStats>,
    },
    /// The caller cancelled.
    #[error("cancelled; closest approach {:.4} rad from the goal", closest.distance)]
    Cancelled {
        /// The closest approach.
        closest: Closest,
        /// Statistics.
        stats: Box<PlanStats>,
    },
    /// A setting is unusable.
    #[error("bad planner setting: {message}")]
    Settings {
        /// What is wrong.
        message: String,
    },
}

/// What to try when a search ran out of iterations or time: the beam search most often circles
/// a pocket of the CFV that its dist-to-goal ranking keeps it in.
const LIMIT_ADVICE: &str = "the search may be circling a pocket of the CFV: plan coarse to \
     fine, widen the beam k, paint more free space towards the goal, or raise the limit";

fn exhausted_message(closest: &Closest, searched_all: bool) -> String {
    if searched_all {
        format!(
            "no path: every configuration the beam search could reach from the start at this ε \
             was searched; closest approach {:.4} rad from the goal (paint free space that joins \
             that configuration to the goal, or plan at a smaller ε)",
            closest.distance
        )
    } else {
        format!(
            "the beam is exhausted: no valid unvisited neighbours; closest approach {:.4} rad \
             from the goal (let the search go on from the frontier, paint more free space around \
             that configuration, widen the beam k, or plan coarse to fine or with RRT-Connect)",
            closest.distance
        )
    }
}

impl PlanError {
    /// The statistics of a search that ran and stopped.
    pub fn stats(&self) -> Option<&PlanStats> {
        match self {
            Self::BeamExhausted { stats, .. }
            | Self::IterationLimit { stats, .. }
            | Self::TimeLimit { stats, .. }
            | Self::Cancelled { stats, .. } => Some(stats),
            _ => None,
        }
    }

    /// The closest approach and statistics of a search that ran and stopped, to amend.
    pub fn searched_mut(&mut self) -> Option<(&mut Closest, &mut PlanStats)> {
        match self {
            Self::BeamExhausted { closest, stats, .. }
            | Self::IterationLimit { closest, stats }
            | Self::TimeLimit { closest, stats }
            | Self::Cancelled { closest, stats } => Some((closest, stats)),
            _ => None,
        }
    }
}

/// The configuration nearest the goal that the search reached.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Closest {
    /// The configuration.
    pub q: Joints,
    /// Its dist-to-goal (rad).
    pub distance: f64,
}

/// A path planner.
pub trait Planner: Sync {
    /// The planner's name, as the CLI spells it.
    fn name(&self) -> &'static str;
    /// Plans from `problem.start` to `problem.goal`.
    fn plan(&self, problem: &PlanProblem, control: &JobControl) -> Result<PlanOutcome, PlanError>;
}

/// eq. (4): the Euclidean joint distance to the goal.
pub fn dist_to_goal(q: &Joints, goal: &Joints) -> f64 {
    (q - goal).norm()
}

/// Joint-space length of a path (rad).
pub fn path_length(waypoints: &[Joints]) -> f64 {
    waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Path cost of a whole path.
pub fn path_cost(robot: &RobotModel, cost: &dyn PathCost, waypoints: &[Joints]) -> f64 {
    waypoints
        .windows(2)
        .map(|w| cost.segment(robot, &w[0], &w[1]))
        .sum()
}

/// Checks start and goal, as every planner must first.
pub(crate) fn check_ends(problem: &PlanProblem) -> Result<(), PlanError> {
    problem
        .validator
        .check(&problem.start)
        .map_err(|reason| PlanError::StartInvalid { reason })?;
    problem
        .validator
        .check(&problem.goal)
        .map_err(|reason| PlanError::GoalInvalid { reason })?;
    Ok(())
}

/// Assembles an outcome from waypoints.
pub(crate) fn outcome(
    problem: &PlanProblem,
    waypoints: Vec<Joints>,
    stats: PlanStats,
) -> PlanOutcome {
    let robot = problem.validator.robot();
    PlanOutcome {
        cost: path_cost(robot, problem.cost, &waypoints),
        effort: path_effort(robot, &waypoints),
        joint_path_length: path_length(&waypoints),
        waypoints,
        stats,
    }
}

/// A running clock and limits, shared by the planners.
pub(crate) struct Budget {
    started: Instant,
    limits: PlanLimits,
}

impl Budget {
    pub(crate) fn new(limits: PlanLimits) -> Self {
        Self {
            started: Instant::now(),
            limits,
        }
    }
    pub(crate) fn elapsed_ms(&self) -> f64 {
        self.started.elapsed().as_secs_f64() * 1e3
    }
    /// The limit hit at iteration `it`, if any.
    pub(crate) fn exceeded(
        &self,
        it: usize,
        control: &JobControl,
    ) -> Option<fn(Closest, PlanStats) -> PlanError> {
        if control.cancelled() {
            Some(|closest, stats| PlanError::Cancelled {
                closest,
                stats: Box::new(stats),
            })
        } else if it >= self.limits.max_iterations {
            Some(|closest, stats| PlanError::IterationLimit {
                closest,
                stats: Box::new(stats),
            })
        } else if self.started.elapsed() >= self.limits.max_time {
            Some(|closest, stats| PlanError::TimeLimit {
                closest,
                stats: Box::new(stats),
            })
        } else {
            None
        }
    }
}

/// One leg of a sequential task.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Leg {
    /// The leg's outcome.
    pub outcome: PlanOutcome,
}

/// Plans start → vias… → goal leg by leg (the miniature case study: table, then conveyor).
/// Stops at the first leg that fails, returning its index (0-based) and error.
pub fn plan_sequence(
    planner: &dyn Planner,
    validator: &Validator,
    configurations: &[Joints],
    limits: PlanLimits,
    cost: &dyn PathCost,
    control: &JobControl,
) -> Result<Vec<PlanOutcome>, (usize, Box<PlanError>)> {
    if configurations.len() < 2 {
        let message = "a task needs a start and a goal".into();
        return Err((0, Box::new(PlanError::Settings { message })));
    }
    let mut legs = Vec::with_capacity(configurations.len() - 1);
    for (i, w) in configurations.windows(2).enumerate() {
        let problem = PlanProblem {
            validator,
            start: w[0],
            goal: w[1],
            limits,
            cost,
        };
        legs.push(
            planner
                .plan(&problem, control)
                .map_err(|e| (i, Box::new(e)))?,
        );
    }
    Ok(legs)
}

/// Per-joint step sizes `ε_j` from one value (for every joint) or one per joint.
pub fn eps_from(values: &[f64]) -> Result<Joints, PlanError> {
    let e = match values.len() {
        1 => Joints::repeat(1, values[0]),
        n if (MIN_DOF..=MAX_DOF).contains(&n) => Joints::from_slice(values),
        n => {
            return Err(PlanError::Settings {
                message: format!(
                    "ε needs 1 value or one per joint ({MIN_DOF} or {MAX_DOF}), found {n}"
                ),
            });
        }
    };
    if e.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(PlanError::Settings {
            message: "every ε_j must be a positive angle in radians".into(),
        });
    }
    Ok(e)
}
