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

/// The most iterations a first search may have taken for other searches to be tried
/// (the same factor unguided and one factor lower, in [`plan_task`]).
pub const OTHER_SEARCHES_MAX_FIRST_ITERATIONS: usize = 1500;

/// The fewest iterations another search compared for a leg is given (it gets as many as the
/// first search took when that is more). The unguided search at 4ε needs 193 on Fig. 15's
/// conveyor leg and 213 on Fig. 14's leg with the PUMA bolted at (0.05, −0.15), 0°, the best
/// placement of the 10 × 10 × 4 search (1.972 s; the guided path there takes 2.259 s).
pub const OTHER_SEARCH_MIN_ITERATIONS: usize = 250;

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
    let (first, guide) = full_default(choice)?;
    Some(coarse_stage(&first, lower, guide.unwrap_or(0.0)))
}

/// Where the search one factor lower is tried and the first search was guided by rpar's choice
/// (the guide left unset), the same factor unguided, tried before the search one factor lower:
/// the paper's ranking alone, which takes another route than the guide's where the CFV lets it
/// (Fig. 15's conveyor leg: 16.77 J after post-processing, against the guided route's 20.36 J
/// and the lower factor's 17.97 J). Where it fails, the unguided ranking is circling the CFV's
/// walls, and `plan_task` does not try the search one factor lower, unguided too: on the grid of
/// arms and paintings that one then failed as well, every time (the KR 6's repainted conveyor
/// leg: 114 and 155 ms for nothing).
fn same_factor_unguided(choice: &PlannerChoice, leg: &PlanOutcome) -> Option<(BeamSearch, u32)> {
    let (first, guide) = full_default(choice)?;
    (guide.is_none() && leg.stats.guided).then(|| coarse_stage(&first, leg.stats.coarse, 0.0))
}

/// rpar's full default beam search (the factor left to rpar), and the guide's weight as set.
fn full_default(choice: &PlannerChoice) -> Option<(BeamSearch, Option<f64>)> {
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
    Some((first, *guide))
}

/// A search [`plan_task`] planned for a leg beside others (`PlanStats::tried`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SearchTried {
    /// Its coarse factor.
    pub coarse: u32,
    /// Whether it ranked by the CFV's guide.
    pub guided: bool,
    /// Its iterations: to its path, or all it ran when it found none.
    pub iterations: usize,
    /// Its wall time (ms).
    pub planning_ms: f64,
    /// Its path after post-processing; `None`: it found none within its budget.
    pub path: Option<TriedPath>,
    /// Whether its path is the leg's.
    pub kept: bool,
}

/// A path [`plan_task`] compared, after post-processing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TriedPath {
    /// Its waypoints.
    pub waypoints: usize,
    /// Its gravity effort (J).
    pub effort: f64,
    /// Its cycle time at the task's speed (s).
    pub duration_s: f64,
}

/// The searches compared for one leg: the first's path and what was tried beside it.
struct Comparison<'p, 'a> {
    robot: &'p RobotModel,
    problem: &'p PlanProblem<'a>,
    settings: &'p TaskSettings,
    /// The first search's iterations (each other search's budget, at least
    /// [`OTHER_SEARCH_MIN_ITERATIONS`]).
    first_iterations: usize,
    /// The first path's effort and cycle time, against which every path is scored.
    e0: f64,
    t0: f64,
    tried: Vec<SearchTried>,
    /// The best other path so far, its score and its entry in `tried`.
    best: Option<(f64, usize, PlanOutcome, Vec<Joints>)>,
}

impl<'p, 'a> Comparison<'p, 'a> {
    fn new(
        robot: &'p RobotModel,
        problem: &'p PlanProblem<'a>,
        settings: &'p TaskSettings,
        first: &PlanOutcome,
        post: &[Joints],
    ) -> Self {
        let path = tried_path(robot, post, settings.speed);
        Self {
            robot,
            problem,
            settings,
            first_iterations: first.stats.iterations,
            e0: path.effort.max(1e-9),
            t0: path.duration_s.max(1e-9),
            tried: vec![SearchTried {
                coarse: first.stats.coarse,
                guided: first.stats.guided,
                iterations: first.stats.iterations,
                planning_ms: first.stats.planning_ms,
                path: Some(path),
                kept: true,
            }],
            best: None,
        }
    }

    /// Plans the leg with `search` (a coarse stage at `factor`) within a budget of as many
    /// iterations as the first search took, at least [`OTHER_SEARCH_MIN_ITERATIONS`]
    /// (iterations, not time, so the path kept is the same on any machine), and post-processes
    /// its path; whether it found one (a failure there is no failure of the task, but a
    /// cancellation is the task's). Its path is scored by its effort and cycle time, each
    /// relative to the first path's ([`refine_cost`]; the first scores 2).
    fn try_search(
        &mut self,
        (search, factor): &(BeamSearch, u32),
        control: &JobControl,
    ) -> Result<bool, PlanError> {
        let problem = self.problem;
        let budget = self
            .first_iterations
            .max(OTHER_SEARCH_MIN_ITERATIONS)
            .min(problem.limits.max_iterations);
        let capped = PlanProblem {
            limits: PlanLimits {
                max_iterations: budget,
                ..problem.limits
            },
            ..*problem
        };
        let mut entry = SearchTried {
            coarse: *factor,
            guided: search.guide > 0.0,
            iterations: 0,
            planning_ms: 0.0,
            path: None,
            kept: false,
        };
        let found = match search.plan(&capped, control) {
            Ok(mut other) => {
                other.stats.search = "coarse";
                other.stats.coarse = *factor;
                let speed = self.settings.speed;
                let post = fewest_waypoints(
                    problem.validator,
                    &other.waypoints,
                    self.settings.smooth,
                    speed,
                );
                entry.iterations = other.stats.iterations;
                entry.planning_ms = other.stats.planning_ms;
                entry.path = Some(tried_path(self.robot, &post, speed));
                let score = refine_cost(self.robot, &post, speed, self.e0, self.t0);
                let best = self.best.as_ref().map_or(2.0, |b| b.0);
                if score < best - 1e-9 {
                    self.best = Some((score, self.tried.len(), other, post));
                }
                true
            }
            Err(e @ PlanError::Cancelled { .. }) => return Err(e),
            Err(e) => {
                if let Some(s) = e.stats() {
                    entry.iterations = s.iterations;
                    entry.planning_ms = s.planning_ms;
                }
                false
            }
        };
        self.tried.push(entry);
        Ok(found)
    }

    /// The leg as kept: the first search's outcome and path, or the best other one's, with
    /// every search listed and counted.
    fn finish(mut self, first: &mut PlanOutcome, post: &mut Vec<Joints>) {
        let others: f64 = self.tried[1..].iter().map(|t| t.planning_ms).sum();
        let ms = first.stats.planning_ms + others;
        if let Some((_, at, other, other_post)) = self.best.take() {
            *first = other;
            *post = other_post;
            self.tried[0].kept = false;
            self.tried[at].kept = true;
        }
        first.stats.planning_ms = ms;
        first.stats.tried = self.tried;
    }
}

fn tried_path(robot: &RobotModel, post: &[Joints], speed: f64) -> TriedPath {
    TriedPath {
        waypoints: post.len(),
        effort: path_effort(robot, post).effort,
        duration_s: path_duration(robot, post, speed),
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
    for (i, (o, ends)) in legs.iter_mut().zip(configurations.windows(2)).enumerate() {
        let mut post = fewest_waypoints(validator, &o.waypoints, settings.smooth, settings.speed);
        let problem = PlanProblem {
            validator,
            start: ends[0],
            goal: ends[1],
            limits,
            cost: &GravityEffort,
        };
        // Other searches, post-processed; kept: the lowest in effort and cycle time, each
        // relative to the first path's. The same factor unguided first (when the guide is
        // rpar's), and one factor lower only if that found a path. None after a first search
        // of more than OTHER_SEARCHES_MAX_FIRST_ITERATIONS: a leg that hard has a narrow
        // passage, where a finer coarse lattice is no cheaper and the wait would double.
        // `planning_ms` counts every search, one that fails too.
        if let Some(lower) = lower_factor(&settings.planner, o)
            .filter(|_| o.stats.iterations <= OTHER_SEARCHES_MAX_FIRST_ITERATIONS)
        {
            let cancelled = |e| (i, Box::new(e));
            let mut comparison = Comparison::new(robot, &problem, settings, o, &post);
            let go_on = match same_factor_unguided(&settings.planner, o) {
                Some(same) => comparison.try_search(&same, control).map_err(cancelled)?,
                None => true,
            };
            if go_on {
                comparison.try_search(&lower, control).map_err(cancelled)?;
            }
            comparison.finish(o, &mut post);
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
