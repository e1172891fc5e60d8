//! A whole Class I task, as the CLI, the planner plugin and scripted scenes run it: every leg
//! from start through the intermediate configurations to the goal planned in the CFV, each leg
//! shortened and smoothed (validated), the legs joined and timed under the robot's limits.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::guide::GUIDE_WEIGHT;
use super::post::refine_cost;
use super::{
    BeamSearch, GravityEffort, Neighbourhood, PlanError, PlanLimits, PlanOutcome, PlanProblem,
    Planner, RrtConnect, TimedPath, path_cost, path_duration, path_length, plan_sequence, refine,
    shortcut, smooth, time_parameterise,
};
use crate::dynamics::{Effort, path_effort};
use crate::job::JobControl;
use crate::robot::{Joints, RobotModel};
use crate::validity::Validator;

/// Which planner, with its settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerChoice {
    /// The paper's beam search (§3.3).
    Beam {
        /// Beam width `k`.
        k: usize,
        /// Perturbation `ε` per joint (degrees): one value for all joints, or six.
        eps_deg: Vec<f64>,
        /// Neighbourhood.
        #[serde(default)]
        neighbourhood: Neighbourhood,
        /// Coarse to fine: search at `coarse·ε`, then refine at `ε`; 0 (the default): the factor
        /// picked for each leg ([`super::auto_coarse`]); 1: the plain search at `ε`.
        #[serde(default)]
        coarse: u32,
        /// Threads that check each iteration's candidates (0, the default: `RPAR_THREADS`'s
        /// count, or one per core).
        /// The path is the same whatever the count.
        #[serde(default)]
        threads: usize,
        /// Go on from the frontier when every path dies instead of stopping (true, the default;
        /// false: the paper's search exactly, which stops with "beam exhausted").
        #[serde(default = "super::beam::yes")]
        backtrack: bool,
        /// `paper`: the paper's search exactly (§3.3), whatever `coarse` and `backtrack` say:
        /// no coarse stage, no backtracking.
        #[serde(default)]
        search: Search,
        /// The CFV's guide ([`super::Guide`]): candidates ranked by their joint distance to the
        /// goal plus this many radians for each reach of the end-effector's way to the goal
        /// through the CFV. Unset: rpar's choice, [`GUIDE_WEIGHT`] for the full default search
        /// (the factor left to rpar, going on from the frontier), none for a fixed factor, no
        /// backtracking or the paper's search; 0: none.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        guide: Option<f64>,
    },
    /// RRT-Connect.
    RrtConnect,
}

impl Default for PlannerChoice {
    fn default() -> Self {
        let b = BeamSearch::default();
        Self::Beam {
            k: b.k,
            eps_deg: vec![b.eps[0].to_degrees()],
            neighbourhood: b.neighbourhood,
            coarse: b.coarse,
            threads: b.threads,
            backtrack: b.backtrack,
            search: Search::Default,
            guide: None,
        }
    }
}

impl PlannerChoice {
    /// The planner.
    pub fn planner(&self) -> Result<Box<dyn Planner + Send + Sync>, PlanError> {
        Ok(match self.beam()? {
            Some((beam, true)) => {
                // The full default (the factor left to rpar, going on from the frontier) is
                // guided by the CFV, keeps the coarse path for the post-processing, and also
                // searches from the goal when the forward search runs long; a fixed factor or no
                // backtracking is the one search asked for.
                let reverse = BeamSearch {
                    threads: 1,
                    ..beam.clone()
                };
                Box::new(super::both_ends::BothEnds {
                    forward: beam,
                    reverse,
                })
            }
            Some((beam, false)) => Box::new(beam),
            None => Box::new(RrtConnect::default()),
        })
    }

    /// The beam search this choice runs and whether it is the full default (the factor left to
    /// rpar, going on from the frontier: guided unless the guide is set, the coarse path kept,
    /// [`BeamSearch::fine`]); `None` for RRT-Connect.
    fn beam(&self) -> Result<Option<(BeamSearch, bool)>, PlanError> {
        let Self::Beam {
            k,
            eps_deg,
            neighbourhood,
            coarse,
            threads,
            backtrack,
            search,
            guide,
        } = self
        else {
            return Ok(None);
        };
        if *k == 0 {
            return Err(PlanError::Settings {
                message: "the beam width k must be at least 1".into(),
            });
        }
        if guide.is_some_and(|w| !(w.is_finite() && w >= 0.0)) {
            return Err(PlanError::Settings {
                message: "the guide's weight must be a finite number, at least 0".into(),
            });
        }
        let eps: Vec<f64> = eps_deg.iter().map(|d| d.to_radians()).collect();
        let eps = super::eps_from(&eps)?;
        Ok(Some(match search {
            Search::Paper => (
                BeamSearch {
                    neighbourhood: *neighbourhood,
                    threads: *threads,
                    ..BeamSearch::paper(*k, eps)
                },
                false,
            ),
            Search::Default => {
                let full = *coarse == 0 && *backtrack;
                let beam = BeamSearch {
                    k: *k,
                    eps,
                    neighbourhood: *neighbourhood,
                    coarse: *coarse,
                    fine: !full,
                    threads: *threads,
                    backtrack: *backtrack,
                    guide: guide.unwrap_or(if full { GUIDE_WEIGHT } else { 0.0 }),
                };
                (beam, full)
            }
        }))
    }
}

/// Which beam search runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Search {
    /// rpar's search: coarse to fine as `coarse` says, going on from the frontier as
    /// `backtrack` says.
    #[default]
    Default,
    /// The paper's §3.3 search exactly: at `ε` only, stopping when every path dies.
    Paper,
}

/// Settings of a whole task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSettings {
    /// The planner.
    #[serde(default)]
    pub planner: PlannerChoice,
    /// Iteration limit per leg.
    #[serde(default = "d_iterations")]
    pub max_iterations: usize,
    /// Time limit per leg (s).
    #[serde(default = "d_time")]
    pub max_time_s: f64,
    /// Rounds of validated corner cutting after shortcutting.
    #[serde(default = "d_smooth")]
    pub smooth: usize,
    /// Sample period of the timed path (s).
    #[serde(default = "d_dt")]
    pub dt: f64,
    /// Fraction of the robot's speed limits used, (0, 1].
    #[serde(default = "d_speed")]
    pub speed: f64,
}

fn d_iterations() -> usize {
    20_000
}
fn d_time() -> f64 {
    30.0
}
fn d_smooth() -> usize {
    2
}
fn d_dt() -> f64 {
    0.01
}
fn d_speed() -> f64 {
    1.0
}

impl Default for TaskSettings {
    fn default() -> Self {
        Self {
            planner: PlannerChoice::default(),
            max_iterations: d_iterations(),
            max_time_s: d_time(),
            smooth: d_smooth(),
            dt: d_dt(),
            speed: d_speed(),
        }
    }
}

impl TaskSettings {
    /// Checks the numbers.
    pub fn check(&self) -> Result<(), PlanError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !(positive(self.max_time_s)
            && positive(self.dt)
            && self.speed > 0.0
            && self.speed <= 1.0)
        {
            return Err(PlanError::Settings {
                message: "max_time_s and dt must be positive and speed in (0, 1]".into(),
            });
        }
        self.planner.planner().map(|_| ())
    }
}

/// A planned task.
#[derive(Clone, Debug)]
pub struct TaskPlan {
    /// The planner's name.
    pub planner: String,
    /// Each leg as planned.
    pub legs: Vec<PlanOutcome>,
    /// Each leg after shortcutting and smoothing.
    pub leg_waypoints: Vec<Vec<Joints>>,
    /// The joined waypoints.
    pub waypoints: Vec<Joints>,
    /// The timed path.
    pub timed: TimedPath,
    /// Gravity effort of the joined path.
    pub effort: Effort,
    /// Cost under the gravity-effort cost.
    pub cost: f64,
    /// Joint-space length (rad).
    pub joint_path_length: f64,
}

impl TaskPlan {
    /// Where the robot must stop in [`TaskPlan::waypoints`]: the start, each intermediate goal
    /// and the goal (the legs' ends), for programs that blend through the other waypoints.
    pub fn stops(&self) -> Vec<usize> {
        let mut at = 0;
        let mut out = vec![0];
        for leg in &self.leg_waypoints {
            at += leg.len().saturating_sub(1);
            out.push(at);
        }
        out.dedup();
        out
    }
}

/// The most iterations a first search may have taken for the search one factor lower to be
/// tried ([`lower_factor`], in [`plan_task`]).
pub const SECOND_SEARCH_MAX_ITERATIONS: usize = 1500;

/// Segment checks that [`refine`] may spend on one leg.
const REFINE_MOVES: usize = 400;

/// A leg's path as a programmer would write it: shortcut, corners cut by `smooth` rounds of
/// validated corner cutting, then shortcut again over the cut corners, so that the fewest
/// waypoints remain whose segments pass the planner's own segment check. The robot stops at
/// every waypoint of the timed path and a program blends through them, so each waypoint left
/// costs cycle time and a line of the program. Never longer than the search's path. Last, the
/// waypoints left are moved to lower the effort and the cycle time at `speed` ([`refine`]).
pub fn fewest_waypoints(
    validator: &Validator,
    path: &[Joints],
    smooth_rounds: usize,
    speed: f64,
) -> Vec<Joints> {
    let cut = smooth(validator, &shortcut(validator, path), smooth_rounds, 0.25);
    refine(validator, &shortcut(validator, &cut), speed, REFINE_MOVES)
}

/// The coarse stage alone of `beam` at `factor`, ranked with `guide`: no fallback to the plain
/// search when its beam dies and no refinement, since for another route a coarse path is what is
/// wanted, and a fallback's wander at ε is what the budget is there to cut short (on the KR 6's
/// Fig. 15 legs it took 120–270 ms for nothing).
fn coarse_stage(beam: &BeamSearch, factor: u32, guide: f64) -> (BeamSearch, u32) {
    let stage = BeamSearch {
        eps: beam.eps * f64::from(factor),
        coarse: 1,
        backtrack: false,
        guide,
        ..beam.clone()
    };
    (stage, factor)
}

/// With the coarse factor left to rpar and the largest factor picked, the search one factor
/// lower (still coarse, so still fast): the lattices differ, and so do the paths left after
/// post-processing. Unguided unless the guide is set (it is there for another route; guided,
/// it lost Fig. 15's table leg a waypoint and 19 % of its cycle time). `None` when the user set
/// the factor, for the paper's search and for other planners.
fn lower_factor(choice: &PlannerChoice, leg: &PlanOutcome) -> Option<(BeamSearch, u32)> {
    let lower = leg.stats.coarse.checked_sub(1).filter(|&c| c >= 3)?;
    let PlannerChoice::Beam {
        coarse: 0,
        search: Search::Default,
        guide,
        ..
    } = choice
    else {
        return None;
    };
    let (first, _) = choice.beam().ok()??;
    Some(coarse_stage(&first, lower, guide.unwrap_or(0.0)))
}

/// The leg planned by `search` (a coarse stage at `factor`) within a budget of as many
/// iterations as the first search took, at least 200 (iterations, not time, so the path kept is
/// the same on any machine), and post-processed; with the time it took either way (a failure
/// there is no failure of the task).
fn other_search(
    (search, factor): &(BeamSearch, u32),
    first_iterations: usize,
    problem: &PlanProblem,
    settings: &TaskSettings,
    control: &JobControl,
) -> (f64, Option<(PlanOutcome, Vec<Joints>)>) {
    let budget = first_iterations.max(200).min(problem.limits.max_iterations);
    let capped = PlanProblem {
        validator: problem.validator,
        start: problem.start,
        goal: problem.goal,
        limits: PlanLimits {
            max_iterations: budget,
            ..problem.limits
        },
        cost: problem.cost,
    };
    match search.plan(&capped, control) {
        Ok(mut other) => {
            other.stats.search = "coarse";
            other.stats.coarse = *factor;
            let post = fewest_waypoints(
                problem.validator,
                &other.waypoints,
                settings.smooth,
                settings.speed,
            );
            (other.stats.planning_ms, Some((other, post)))
        }
        Err(e) => (e.stats().map_or(0.0, |s| s.planning_ms), None),
    }
}

/// Plans `configurations` (start, intermediates, goal) leg by leg in `validator`'s CFV.
pub fn plan_task(
    robot: &RobotModel,
    validator: &Validator,
    configurations: &[Joints],
    settings: &TaskSettings,
    control: &JobControl,
) -> Result<TaskPlan, (usize, Box<PlanError>)> {
    settings.check().map_err(|e| (0, Box::new(e)))?;
    let planner = settings.planner.planner().map_err(|e| (0, Box::new(e)))?;
    let limits = PlanLimits {
        max_iterations: settings.max_iterations,
        max_time: Duration::from_secs_f64(settings.max_time_s),
    };
    let legs = plan_sequence(
        planner.as_ref(),
        validator,
        configurations,
        limits,
        &GravityEffort,
        control,
    )?;
    let mut legs = legs;
    let mut waypoints: Vec<Joints> = Vec::new();
    let mut leg_waypoints = Vec::new();
    for (o, ends) in legs.iter_mut().zip(configurations.windows(2)) {
        let mut post = fewest_waypoints(validator, &o.waypoints, settings.smooth, settings.speed);
        let problem = PlanProblem {
            validator,
            start: ends[0],
            goal: ends[1],
            limits,
            cost: &GravityEffort,
        };
        // One factor lower, post-processed; kept: the lower effort and cycle time, each
        // relative to the first path's. Not after a first search of more than
        // SECOND_SEARCH_MAX_ITERATIONS: a leg that hard has a narrow passage, where a finer
        // coarse lattice is no cheaper and the wait would double. `planning_ms` counts both,
        // a second search that fails too.
        o.stats.searches = 1;
        if let Some(lower) = lower_factor(&settings.planner, o)
            .filter(|_| o.stats.iterations <= SECOND_SEARCH_MAX_ITERATIONS)
        {
            let (spent, other) =
                other_search(&lower, o.stats.iterations, &problem, settings, control);
            let ms = o.stats.planning_ms + spent;
            if let Some((other, other_post)) = other {
                let first_coarse = o.stats.coarse;
                let e0 = path_effort(robot, &post).effort.max(1e-9);
                let t0 = path_duration(robot, &post, settings.speed).max(1e-9);
                let better = refine_cost(robot, &other_post, settings.speed, e0, t0) < 2.0 - 1e-9;
                if better {
                    *o = other;
                    post = other_post;
                }
                o.stats.searches = 2;
                o.stats.also_tried = if better { first_coarse } else { lower.1 };
            }
            o.stats.planning_ms = ms;
        }
        let skip = usize::from(!waypoints.is_empty());
        waypoints.extend(post.iter().skip(skip).copied());
        leg_waypoints.push(post);
    }
    let timed = time_parameterise(robot, &waypoints, settings.dt, settings.speed);
    Ok(TaskPlan {
        planner: planner.name().to_string(),
        effort: path_effort(robot, &waypoints),
        cost: path_cost(robot, &GravityEffort, &waypoints),
        joint_path_length: path_length(&waypoints),
        legs,
        leg_waypoints,
        waypoints,
        timed,
    })
}
