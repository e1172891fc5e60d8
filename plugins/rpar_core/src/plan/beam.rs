//! The beam search of §3.3, as the paper specifies it, with the swept check on every segment.
//!
//! At most `k` paths are kept. Each iteration builds the neighbourhood of every path's latest
//! node by perturbing joints by `±ε_j`, drops invalid neighbours (past a joint limit, a part
//! outside the workspace or the CFV, or a segment from the parent that leaves it), and keeps the
//! `k` with the smallest dist-to-goal (eq. (4)). A node with `|q_j − q_jG| ≤ ε_j` for every joint
//! (eq. (5)) is joined straight to the exact goal when that segment is valid. All nodes lie on the
//! lattice `start + ε ⊙ ℤ⁶`; when two paths reach the same lattice point only the cheaper one is
//! kept (the path cost is pluggable; the paper's is gravity effort). Ties are broken by cost and
//! then by lattice index, so the search is deterministic.
//!
//! Candidates are validated lazily in rank order until `k` are valid, which selects exactly the
//! `k` best valid ones with far fewer checks.
//!
//! When every path dies (backtracking, on by default): the paper's search stops there, and it
//! does so often (on the reference task at `k` = 1 and 2 for every `ε` tried). Instead the next
//! iteration draws its candidates from the frontier, every kept node's lattice neighbours not
//! yet checked from it, best dist-to-goal first, and the search goes on from the `k` valid ones
//! it keeps. Until the beam first dies the search is the paper's, node for node; with
//! backtracking it fails only when the frontier is empty, by which time it has kept every
//! lattice point reachable from the start.
//!
//! Coarse to fine (the default): with `coarse = c > 1` the same search first runs at `c·ε`,
//! whose lattice holds the fine one's every `c`-th point, and then refines the coarse path at
//! `ε`: a fine search from each coarse waypoint to the next (a few iterations each, since they
//! are at most `c·ε` apart per joint), the last to the exact goal. Every node and segment is
//! checked as in the plain search, so the path is as valid; it is found in a fraction of the
//! iterations when the plain search's `ε` steps would wander along a long CFV. When the coarse
//! search finds nothing (a passage narrower than its steps), the plain search runs with what is
//! left of the limits. `coarse = 0` (the default) picks `c` for the task ([`auto_coarse`]): the
//! largest `c ≤ 4` at which both the start and the goal can take a `c·ε` step inside the CFV;
//! `coarse = 1` is the plain search. [`BeamSearch::paper`] is the paper's search exactly: no
//! coarse stage and no backtracking.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, HashSet};

use serde::{Deserialize, Serialize};

use super::checker::{Checker, MAX_THREADS, default_threads};
use super::guide::Guide;
use super::{
    Budget, Closest, PlanError, PlanLimits, PlanOutcome, PlanProblem, PlanStats, Planner,
    check_ends, dist_to_goal, outcome,
};
use crate::job::{JobControl, Progress};
use crate::robot::{Joints, MAX_DOF};
use crate::validity::Validator;

/// Which perturbations form a node's neighbourhood.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Neighbourhood {
    /// The `2n` single-joint moves `±ε_j` (the default): 12 candidates per node instead of 728,
    /// every step the same size per joint, and a diagonal move is still reached in a few steps.
    #[default]
    Axis,
    /// The full `{−ε, 0, +ε}ⁿ` set without the zero move: 728 candidates per node for six joints.
    Full,
}

/// The paper's beam search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeamSearch {
    /// Beam width `k`: how many paths are kept.
    pub k: usize,
    /// Per-joint perturbation `ε_j` (rad).
    pub eps: Joints,
    /// The neighbourhood.
    pub neighbourhood: Neighbourhood,
    /// Coarse to fine: search at `coarse·ε` first, then refine at `ε` (see [`Self::fine`]); 0
    /// (the default): the factor [`auto_coarse`] picks for the task; 1: the plain search at `ε`
    /// alone.
    #[serde(default)]
    pub coarse: u32,
    /// With a coarse factor: whether the coarse path is refined at `ε`, a fine search from each
    /// coarse waypoint to the next (true, the default), or kept as the coarse search found it
    /// (false; every segment checked like any other, and every waypoint on the fine lattice
    /// still, the coarse lattice being part of it). The refinement is three quarters of a
    /// case-study leg's iterations (Fig. 14: 56 of 74), and a caller that shortcuts the path
    /// afterwards ([`super::plan_task`]) throws its detail away: the case studies' paths after
    /// post-processing are the same without it (BENCHMARKS.md). rpar's full default search
    /// ([`super::PlannerChoice`] with the factor left to rpar) keeps the coarse path.
    #[serde(default = "yes")]
    pub fine: bool,
    /// Threads that check an iteration's candidates (0, the default: `RPAR_THREADS`'s count, or
    /// one per core; at most [`MAX_THREADS`]). The path, iterations and expansions are the same
    /// for every thread count; only the wall time and the number of checks differ (threads
    /// check a few candidates past the `k`-th valid one). Measured on two cores (BENCHMARKS.md): the
    /// reference task 21.1 → 15.8 ms with two threads, Fig. 14's leg 2.04 → 1.61 s. While other
    /// searches run in the process, the helpers share the cores with them.
    #[serde(default)]
    pub threads: usize,
    /// When every path dies, go on from the frontier instead of stopping (true, the default).
    /// The paper's search stops there ("beam exhausted") although a path may exist past the
    /// pocket its greedy ranking led it into. With `backtrack` the next iteration draws its
    /// candidates from every kept node's unchecked lattice neighbours, best dist-to-goal first,
    /// and the search goes on as before from what it keeps. Until the beam first dies the
    /// search is the paper's, node for node; it fails only when no kept node has an unchecked
    /// neighbour left (or at the limits).
    #[serde(default = "yes")]
    pub backtrack: bool,
    /// Rank candidates by their joint distance to the goal plus this many radians for each
    /// reach of the end-effector's way to the goal through the CFV ([`Guide`]); 0, the default,
    /// ranks by the joint distance alone, as the paper does.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub guide: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Serde's default for a setting that is on unless turned off.
pub(super) fn yes() -> bool {
    true
}

impl Default for BeamSearch {
    fn default() -> Self {
        Self {
            k: 8,
            eps: Joints::repeat(6, 0.05),
            neighbourhood: Neighbourhood::Axis,
            coarse: 0,
            fine: true,
            threads: 0,
            backtrack: true,
            guide: 0.0,
        }
    }
}

/// The largest coarse factor [`auto_coarse`] picks.
pub const AUTO_COARSE_MAX: u32 = 4;

/// The coarse factor for a task when none is set: the largest `c` from [`AUTO_COARSE_MAX`] down
/// to 2 at which the start and the goal each have a single-joint step of `±c·ε_j` whose segment
/// is valid (so that the coarse lattice can be left at the start and entered near the goal);
/// 1 (the plain search) when no such `c` exists. At most `2·n` segment checks per end and
/// factor, a few milliseconds.
pub fn auto_coarse(v: &Validator, start: &Joints, goal: &Joints, eps: &Joints) -> u32 {
    let robot = v.robot();
    let free_step = |q: &Joints, c: u32| {
        (0..q.len()).any(|j| {
            [1.0, -1.0].into_iter().any(|s| {
                let mut to = *q;
                to[j] += s * f64::from(c) * eps[j];
                robot.within_limits(&to, 0.0) && v.segment_from_valid_ok(q, &to)
            })
        })
    };
    (2..=AUTO_COARSE_MAX)
        .rev()
        .find(|&c| free_step(start, c) && free_step(goal, c))
        .unwrap_or(1)
}

impl BeamSearch {
    /// The paper's search exactly (§3.3): width `k` and steps `eps`, no coarse stage, and no
    /// backtracking, so it stops with "beam exhausted" when every path dies.
    pub fn paper(k: usize, eps: Joints) -> Self {
        Self {
            k,
            eps,
            neighbourhood: Neighbourhood::Axis,
            coarse: 1,
            fine: true,
            threads: 0,
            backtrack: false,
            guide: 0.0,
        }
    }

    /// Which search this is, as reports name it: `paper`, `plain` (at `ε` with backtracking),
    /// `coarse_to_fine`, or `coarse` (the coarse path kept, [`Self::fine`] off).
    pub fn search_name(&self, coarse: u32) -> &'static str {
        if coarse > 1 && self.fine {
            "coarse_to_fine"
        } else if coarse > 1 {
            "coarse"
        } else if self.backtrack {
            "plain"
        } else {
            "paper"
        }
    }
}

type Key = [i32; MAX_DOF];

/// A fast hasher for lattice keys and node–offset pairs (small integers; the search is local, so
/// no key is chosen by an adversary). The standard hasher's `SipHash` was a third of the ranking's
/// time on Fig. 15's table leg, whose visited map grows to 280,000 points. Only lookups use the
/// maps, never their order, so the search is the same.
#[derive(Default)]
struct LatticeHasher(u64);

impl LatticeHasher {
    fn add(&mut self, w: u64) {
        self.0 = (self.0.rotate_left(26) ^ w).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

impl std::hash::Hasher for LatticeHasher {
    fn finish(&self) -> u64 {
        let h = self.0;
        (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9) ^ (h >> 32)
    }
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..c.len()].copy_from_slice(c);
            self.add(u64::from_le_bytes(w));
        }
    }
    fn write_u16(&mut self, v: u16) {
        self.add(u64::from(v));
    }
    fn write_u32(&mut self, v: u32) {
        self.add(u64::from(v));
    }
    fn write_usize(&mut self, v: usize) {
        self.add(v as u64);
    }
}

type Lattice = std::hash::BuildHasherDefault<LatticeHasher>;
type Visited = HashMap<Key, f64, Lattice>;

struct Node {
    key: Key,
    q: Joints,
    parent: Option<usize>,
    cost: f64,
}

impl BeamSearch {
    /// `ε` for an `n`-joint robot: as given, or one value for every joint.
    fn eps_for(&self, n: usize) -> Result<Joints, PlanError> {
        if self.eps.len() == n {
            Ok(self.eps)
        } else if !self.eps.is_empty() && self.eps.iter().all(|e| *e == self.eps[0]) {
            Ok(Joints::repeat(n, self.eps[0]))
        } else {
            Err(PlanError::Settings {
                message: format!(
                    "ε has {} values but the robot has {n} joints",
                    self.eps.len()
                ),
            })
        }
    }

    fn offsets(&self, n: usize) -> Vec<Key> {
        match self.neighbourhood {
            Neighbourhood::Axis => {
                let mut v = Vec::with_capacity(2 * n);
                for j in 0..n {
                    for s in [1, -1] {
                        let mut k = [0; MAX_DOF];
                        k[j] = s;
                        v.push(k);
                    }
                }
                v
            }
            Neighbourhood::Full => {
                let mut v = Vec::with_capacity(3usize.pow(n as u32) - 1);
                for code in 0..3usize.pow(n as u32) {
                    let mut k = [0; MAX_DOF];
                    let mut c = code;
                    for x in k.iter_mut().take(n) {
                        *x = (c % 3) as i32 - 1;
                        c /= 3;
                    }
                    if k != [0; MAX_DOF] {
                        v.push(k);
                    }
                }
                v
            }
        }
    }
}

impl Planner for BeamSearch {
    fn name(&self) -> &'static str {
        "beam"
    }

    fn plan(&self, problem: &PlanProblem, control: &JobControl) -> Result<PlanOutcome, PlanError> {
        self.with_checker(problem.validator, |checker| {
            let threads = checker.threads();
            self.plan_with(problem, control, checker)
                .map(|mut o| {
                    o.stats.threads = threads;
                    o
                })
                .map_err(|mut e| {
                    if let Some((_, s)) = e.searched_mut() {
                        s.threads = threads;
                    }
                    e
                })
        })
    }
}

impl BeamSearch {
    /// The search, plain or coarse to fine, its candidates checked by `checker`.
    fn plan_with(
        &self,
        problem: &PlanProblem,
        control: &JobControl,
        checker: &Checker,
    ) -> Result<PlanOutcome, PlanError> {
        let started = std::time::Instant::now();
        let v = problem.validator;
        let checks0 = v.checks();
        let n = v.robot().dof();
        let eps = self.eps_for(n)?;
        let factor = match self.coarse {
            0 => {
                check_ends(problem)?;
                auto_coarse(v, &problem.start, &problem.goal, &eps)
            }
            c => c,
        };
        let named = |mut o: PlanOutcome, search: &'static str| {
            o.stats.search = search;
            o.stats.coarse = factor;
            o.stats.guided = self.guide > 0.0;
            o.stats.validity_checks = v.checks() - checks0;
            o.stats.planning_ms = started.elapsed().as_secs_f64() * 1e3;
            o
        };
        let guide =
            (self.guide > 0.0).then(|| Guide::to_configuration(v, &problem.goal, self.guide));
        let guide = guide.as_ref();
        if factor <= 1 {
            return self
                .plain(problem, control, checker, guide)
                .map(|o| named(o, self.search_name(1)));
        }
        // The coarse stage stops when its beam dies: the plain search then takes over at ε,
        // where a narrow passage the coarse steps cannot enter is searched properly.
        let coarse = BeamSearch {
            eps: eps * f64::from(factor),
            coarse: 1,
            backtrack: false,
            ..self.clone()
        };
        let fine = BeamSearch {
            eps,
            coarse: 1,
            ..self.clone()
        };
        let mut stats = PlanStats {
            planner: self.name(),
            search: "coarse_to_fine",
            coarse: factor,
            ..Default::default()
        };
        let left = |stats: &PlanStats| limits_left(problem, stats, started);
        let rough = match coarse.plain(problem, control, checker, guide) {
            Ok(o) => o,
            Err(e) => {
                if matches!(e, PlanError::Cancelled { .. }) {
                    return Err(e);
                }
                // Too coarse for this CFV: the plain search, in what is left of the limits.
                if let Some(s) = e.stats() {
                    add_counts(&mut stats, s);
                }
                let rest = piece_of(problem, problem.start, problem.goal, left(&stats));
                return match fine.plain(&rest, control, checker, guide) {
                    Ok(mut o) => {
                        add_counts(&mut stats, &o.stats);
                        o.stats = stats;
                        Ok(named(o, "coarse_to_fine_fell_back"))
                    }
                    // Both stages' counts, and the nearer of their closest approaches: the
                    // coarse stage may have spent the whole limit.
                    Err(mut f) => {
                        let mut e = e;
                        if let (Some((closest, s)), Some((coarse_closest, _))) =
                            (f.searched_mut(), e.searched_mut())
                        {
                            add_counts(&mut stats, s);
                            stats.search = "coarse_to_fine_fell_back";
                            stats.validity_checks = v.checks() - checks0;
                            stats.planning_ms = started.elapsed().as_secs_f64() * 1e3;
                            *s = stats;
                            if coarse_closest.distance < closest.distance {
                                *closest = coarse_closest.clone();
                            }
                        }
                        Err(f)
                    }
                };
            }
        };
        add_counts(&mut stats, &rough.stats);
        let path = if self.fine {
            fine.refine_coarse(
                problem,
                &rough.waypoints,
                (&mut stats, started),
                control,
                checker,
            )?
        } else {
            rough.waypoints
        };
        Ok(named(
            outcome(problem, path, stats),
            self.search_name(factor),
        ))
    }
}

/// Adds a search's counts to a leg's.
fn add_counts(stats: &mut PlanStats, s: &PlanStats) {
    stats.iterations += s.iterations;
    stats.expanded += s.expanded;
    stats.refills += s.refills;
}

/// What is left of `problem`'s limits after `stats.iterations` and the time since `started`.
fn limits_left(
    problem: &PlanProblem,
    stats: &PlanStats,
    started: std::time::Instant,
) -> PlanLimits {
    PlanLimits {
        max_iterations: problem
            .limits
            .max_iterations
            .saturating_sub(stats.iterations),
        max_time: problem.limits.max_time.saturating_sub(started.elapsed()),
    }
}

/// `problem` between two other configurations, with these limits.
fn piece_of<'a>(
    problem: &PlanProblem<'a>,
    start: Joints,
    goal: Joints,
    limits: PlanLimits,
) -> PlanProblem<'a> {
    PlanProblem {
        validator: problem.validator,
        start,
        goal,
        limits,
        cost: problem.cost,
    }
}

/// The most iterations a fine search gets to refine one coarse step.
const REFINE_ITERATIONS: usize = 400;

impl BeamSearch {
    /// Refines a coarse path with this (fine) search, a piece between consecutive coarse
    /// waypoints at a time, adding its counts to the leg's `stats`.
    fn refine_coarse(
        &self,
        problem: &PlanProblem,
        waypoints: &[Joints],
        (stats, started): (&mut PlanStats, std::time::Instant),
        control: &JobControl,
        checker: &Checker,
    ) -> Result<Vec<Joints>, PlanError> {
        // Refine: a fine search between consecutive coarse waypoints; a piece the fine search
        // cannot do in its share keeps the coarse segment, which is valid already.
        let mut path = vec![problem.start];
        for w in waypoints.windows(2) {
            let from = path[path.len() - 1];
            // A piece is one coarse step: a fine search that has not done it in
            // REFINE_ITERATIONS will not (it searches the whole CFV for a hop the coarse step
            // already made); measured, a KR 6 leg on Fig. 15 spent 20,000 iterations in such
            // pieces, the case studies' pieces take a few each.
            let mut limits = limits_left(problem, stats, started);
            limits.max_iterations = limits.max_iterations.min(REFINE_ITERATIONS);
            let piece = piece_of(problem, from, w[1], limits);
            match self.plain(&piece, control, checker, None) {
                Ok(o) => {
                    add_counts(stats, &o.stats);
                    path.extend(o.waypoints.into_iter().skip(1));
                }
                Err(e @ PlanError::Cancelled { .. }) => return Err(e),
                Err(e) => {
                    if let Some(s) = e.stats() {
                        add_counts(stats, s);
                    }
                    if problem.validator.check_segment(&from, &w[1]).is_err() {
                        // `from` is the coarse waypoint itself, so this segment was checked
                        // by the coarse search; kept for safety all the same.
                        return Err(e);
                    }
                    path.push(w[1]);
                }
            }
        }
        Ok(path)
    }

    /// How many threads check candidates: as set, or (0) `RPAR_THREADS`'s or one per core
    /// ([`default_threads`]); never more than `k`.
    pub fn thread_count(&self) -> usize {
        let t = if self.threads == 0 {
            default_threads()
        } else {
            self.threads
        };
        t.clamp(1, MAX_THREADS).min(self.k.max(1))
    }

    /// Runs `f` with a checker on [`Self::thread_count`] threads, made once for the whole plan
    /// (coarse to fine runs many short searches).
    fn with_checker<R: Send>(&self, v: &Validator, f: impl FnOnce(&Checker) -> R + Send) -> R {
        Checker::scoped(v, self.thread_count(), f)
    }

    /// The plain §3.3 search at `ε`: each iteration joins a beam node near the goal to it
    /// (eq. (5)), or builds the beam's neighbourhood ([`PlainSearch::candidates`]), keeps the `k`
    /// best valid candidates ([`PlainSearch::select`]), and, when every path has died, goes on from
    /// the frontier or stops ([`PlainSearch::after_dead_beam`]).
    fn plain(
        &self,
        problem: &PlanProblem,
        control: &JobControl,
        checker: &Checker,
        guide: Option<&Guide>,
    ) -> Result<PlanOutcome, PlanError> {
        if self.k == 0 {
            return Err(PlanError::Settings {
                message: "the beam width k must be at least 1".into(),
            });
        }
        if self.eps.is_empty() || self.eps.iter().any(|e| !(e.is_finite() && *e > 0.0)) {
            return Err(PlanError::Settings {
                message: "every ε_j must be a positive angle in radians".into(),
            });
        }
        let v = problem.validator;
        let checks0 = v.checks();
        let budget = Budget::new(problem.limits);
        check_ends(problem)?;
        let mut run = PlainSearch::new(self, problem, guide)?;
        let finish = |stats: &mut PlanStats, it: usize| {
            stats.iterations = it;
            stats.validity_checks = v.checks() - checks0;
            stats.planning_ms = budget.elapsed_ms();
        };
        let mut it = 0;
        loop {
            if let Some(path) = run.joined_to_goal() {
                finish(&mut run.stats, it);
                return Ok(outcome(problem, path, run.stats));
            }
            if let Some(err) = budget.exceeded(it, control) {
                finish(&mut run.stats, it);
                return Err(err(run.closest, run.stats));
            }
            it += 1;
            let (mut cands, refill) = run.candidates();
            let next = run.select(&mut cands, checker);
            run.grow_frontier(&cands, refill, &next);
            control.report(&Progress {
                iteration: it,
                best: run.closest.distance,
                phase: if refill {
                    "beam (from the frontier)"
                } else {
                    "beam"
                },
                ..Default::default()
            });
            if next.is_empty() && run.after_dead_beam() {
                finish(&mut run.stats, it);
                return Err(PlanError::BeamExhausted {
                    closest: run.closest,
                    stats: Box::new(run.stats),
                    searched_all: run.frontier.is_some(),
                });
            }
            run.beam = next;
        }
    }
}

/// A candidate: its dist-to-goal, lattice key, parent node and offset index.
type Candidate = (f64, Key, usize, u16);

/// A ranked candidate: dist-to-goal, path cost, key, parent and offset.
type Ranked = (f64, f64, Key, usize, u16);

/// One plain search's state on the lattice `start + ε ⊙ ℤⁿ`: the nodes kept, the cheapest cost
/// at every point reached, the beam, the closest approach, and the frontier once the beam has
/// died.
struct PlainSearch<'s, 'p> {
    search: &'s BeamSearch,
    problem: &'s PlanProblem<'p>,
    guide: Option<&'s Guide>,
    eps: Joints,
    offsets: Vec<Key>,
    nodes: Vec<Node>,
    visited: Visited,
    beam: Vec<usize>,
    closest: Closest,
    stats: PlanStats,
    /// Candidates checked and refused, by parent and offset, before the frontier exists: it
    /// leaves them out.
    refused: Vec<(u32, u16)>,
    frontier: Option<Frontier>,
}

impl<'s, 'p> PlainSearch<'s, 'p> {
    fn new(
        search: &'s BeamSearch,
        problem: &'s PlanProblem<'p>,
        guide: Option<&'s Guide>,
    ) -> Result<Self, PlanError> {
        let n = problem.validator.robot().dof();
        let eps = search.eps_for(n)?;
        let start = problem.start;
        let mut visited = Visited::default();
        visited.insert([0; MAX_DOF], 0.0);
        Ok(Self {
            search,
            problem,
            guide,
            eps,
            offsets: search.offsets(n),
            nodes: vec![Node {
                key: [0; MAX_DOF],
                q: start,
                parent: None,
                cost: 0.0,
            }],
            visited,
            beam: vec![0],
            closest: Closest {
                q: start,
                distance: dist_to_goal(&start, &problem.goal),
            },
            stats: PlanStats {
                planner: search.name(),
                ..Default::default()
            },
            refused: Vec::new(),
            frontier: None,
        })
    }

    fn n(&self) -> usize {
        self.eps.len()
    }

    /// The configuration of lattice point `k`.
    fn q_of(&self, k: &Key) -> Joints {
        let (start, eps) = (self.problem.start, self.eps);
        Joints::from_fn(self.n(), |j| start[j] + f64::from(k[j]) * eps[j])
    }

    fn dist(&self, k: &Key) -> f64 {
        self.rank(&self.q_of(k))
    }

    /// What the beam ranks by: the dist-to-goal, plus the guide's term when there is one.
    fn rank(&self, q: &Joints) -> f64 {
        let d = dist_to_goal(q, &self.problem.goal);
        match self.guide {
            Some(g) => d + g.term(self.problem.validator, q),
            None => d,
        }
    }

    fn within(&self, k: &Key) -> bool {
        self.problem
            .validator
            .robot()
            .within_limits(&self.q_of(k), 0.0)
    }

    /// eq. (5), then the exact connection to the goal: the path through the first beam node
    /// within `ε_j` of the goal in every joint whose segment to the goal is valid.
    fn joined_to_goal(&self) -> Option<Vec<Joints>> {
        let (v, goal, eps) = (self.problem.validator, self.problem.goal, self.eps);
        let b = self.beam.iter().copied().find(|&b| {
            let nd = &self.nodes[b];
            let near = (0..self.n()).all(|j| (nd.q[j] - goal[j]).abs() <= eps[j] + 1e-12);
            near && v.check_segment(&nd.q, &goal).is_ok()
        })?;
        let mut path = vec![goal];
        let mut at = Some(b);
        while let Some(i) = at {
            path.push(self.nodes[i].q);
            at = self.nodes[i].parent;
        }
        path.reverse();
        if path.len() >= 2 && (path[path.len() - 2] - goal).norm() == 0.0 {
            path.pop();
        }
        Some(path)
    }

    /// The neighbourhood of every path's latest node inside the joint limits, in the order the
    /// beam holds it; or, when every path has died, the frontier's best first. Whether the
    /// frontier refilled it.
    fn candidates(&mut self) -> (Vec<Candidate>, bool) {
        let k = self.search.k;
        let mut cands: Vec<Candidate> =
            Vec::with_capacity(self.beam.len().max(k) * self.offsets.len());
        let refill = self.beam.is_empty();
        if let Some(mut f) = self.frontier.take_if(|_| refill) {
            self.stats.refills += 1;
            let count = k * self.offsets.len();
            cands.extend(
                f.take(count, &self.nodes, &self.offsets, &self.visited, |key| {
                    self.dist(key)
                }),
            );
            self.frontier = Some(f);
        }
        let robot = self.problem.validator.robot();
        for &b in &self.beam {
            self.stats.expanded += 1;
            let bkey = self.nodes[b].key;
            for (o, off) in self.offsets.iter().enumerate() {
                let key = add(&bkey, off);
                let q = self.q_of(&key);
                if robot.within_limits(&q, 0.0) {
                    cands.push((self.rank(&q), key, b, o as u16));
                }
            }
        }
        (cands, refill)
    }

    /// The candidates of one group of equal dist-to-goal, ranked: candidates no cheaper than a
    /// path already at their point dropped, the cheapest of each point kept (the first of
    /// equals in the beam's order), then by cost and lattice index.
    fn rank_group(&self, group: &[Candidate]) -> Vec<Ranked> {
        let robot = self.problem.validator.robot();
        let nodes = &self.nodes;
        let mut g: Vec<Ranked> = group
            .iter()
            .filter_map(|&(dist, key, b, o)| {
                let there = self.visited.get(&key).copied();
                // A point reached at no more than the parent's cost is beaten whatever the
                // segment costs (costs are never negative, and adding one never rounds below
                // the parent's): no RNE for it. Most candidates of a search that circles a
                // pocket are such points.
                if there.is_some_and(|c| c <= nodes[b].cost) {
                    return None;
                }
                let cost = nodes[b].cost
                    + self
                        .problem
                        .cost
                        .segment(robot, &nodes[b].q, &self.q_of(&key));
                let beaten = there.is_some_and(|c| c <= cost);
                (!beaten).then_some((dist, cost, key, b, o))
            })
            .collect();
        g.sort_by(|a, b| a.2.cmp(&b.2).then(a.1.total_cmp(&b.1)));
        g.dedup_by(|later, earlier| later.2 == earlier.2);
        g.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
        g
    }

    /// Ranks by dist-to-goal; at equal distance the cheaper path first, then the lattice index.
    /// The path cost (an RNE per candidate) is only needed where the ranking reaches, so it is
    /// worked out one group of equal distance at a time (a lattice point reached from several
    /// parents lies in one group), which gives the order a full sort by (distance, cost, index)
    /// would. In rank order, as many candidates as paths are still wanted (at least one per
    /// thread) are checked at a time until `k` are valid: the same `k` as one by one. While
    /// helpers check, the next batch is ranked. The valid ones become nodes; the new beam.
    fn select(&mut self, cands: &mut [Candidate], checker: &Checker) -> Vec<usize> {
        let k = self.search.k;
        cands.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut groups = cands.chunk_by(|a, b| a.0.total_cmp(&b.0).is_eq());
        let mut ranked: Vec<Ranked> = Vec::new();
        let mut next = Vec::with_capacity(k);
        let mut at = 0;
        while next.len() < k {
            let want = (k - next.len()).max(checker.threads());
            // A group's ranking does not depend on the checks of the groups before it (a point
            // lies in one group only), so it may run ahead while helpers check.
            let mut rank_next = |ranked: &mut Vec<Ranked>, this: &Self| match groups.next() {
                Some(group) => {
                    ranked.extend(this.rank_group(group));
                    true
                }
                None => false,
            };
            while ranked.len() < at + want && rank_next(&mut ranked, self) {}
            if at >= ranked.len() {
                break;
            }
            let end = ranked.len().min(at + want);
            let segs: Vec<(Joints, Joints)> = ranked[at..end]
                .iter()
                .map(|c| (self.nodes[c.3].q, self.q_of(&c.2)))
                .collect();
            let ahead = end + want;
            let ok = {
                let this = &*self;
                checker.check(segs.clone(), &mut || {
                    ranked.len() < ahead && rank_next(&mut ranked, this)
                })
            };
            for (i, (ok, (_, q))) in (at..end).zip(ok.into_iter().zip(segs)) {
                if next.len() == k {
                    break;
                }
                let (_, cost, key, parent, o) = ranked[i];
                if !ok {
                    match self.frontier.as_mut() {
                        Some(f) => f.refuse(parent, o),
                        None => self.refused.push((parent as u32, o)),
                    }
                    continue;
                }
                self.visited.insert(key, cost);
                self.nodes.push(Node {
                    key,
                    q,
                    parent: Some(parent),
                    cost,
                });
                next.push(self.nodes.len() - 1);
                // The closest approach in joint distance, whatever the ranking.
                let distance = dist_to_goal(&q, &self.problem.goal);
                if distance < self.closest.distance {
                    self.closest = Closest { q, distance };
                }
            }
            at = end;
        }
        next
    }

    /// Keeps the frontier up: what a refill took and did not check goes back, and the new
    /// nodes' neighbours join.
    fn grow_frontier(&mut self, cands: &[Candidate], refill: bool, next: &[usize]) {
        let Some(mut f) = self.frontier.take() else {
            return;
        };
        if refill {
            f.put_back(cands, &self.visited);
        }
        for &i in next {
            f.add_node(
                i,
                &self.nodes,
                &self.offsets,
                &self.visited,
                &|k| self.within(k),
                |k| self.dist(k),
            );
        }
        self.frontier = Some(f);
    }

    /// Every path has died: with backtracking the frontier is built the first time (from every
    /// node kept, less the candidates refused so far). Whether the search must stop: no
    /// backtracking, or nothing left on the frontier.
    fn after_dead_beam(&mut self) -> bool {
        if self.search.backtrack && self.frontier.is_none() {
            let refused = std::mem::take(&mut self.refused);
            self.frontier = Some(Frontier::new(
                refused,
                &self.nodes,
                &self.offsets,
                &self.visited,
                &|k| self.within(k),
                |k| self.dist(k),
            ));
        }
        self.frontier.as_ref().is_none_or(Frontier::is_empty)
    }
}

fn add(key: &Key, off: &Key) -> Key {
    std::array::from_fn(|j| key[j] + off[j])
}

/// The candidates a dead beam is refilled from: every kept node's lattice neighbours inside the
/// joint limits, except those checked from it and refused, and points already kept (left out
/// when taken, so that entries need no updating), best dist-to-goal first, then by node and
/// offset. Built the first time the beam dies, then kept up as nodes are added.
struct Frontier {
    heap: BinaryHeap<Reverse<(u64, u32, u16)>>,
    refused: HashSet<(u32, u16), Lattice>,
}

impl Frontier {
    fn new(
        refused: Vec<(u32, u16)>,
        nodes: &[Node],
        offsets: &[Key],
        visited: &Visited,
        within: &dyn Fn(&Key) -> bool,
        dist: impl Fn(&Key) -> f64,
    ) -> Self {
        let mut f = Frontier {
            heap: BinaryHeap::new(),
            refused: refused.into_iter().collect(),
        };
        for i in 0..nodes.len() {
            f.add_node(i, nodes, offsets, visited, within, &dist);
        }
        f
    }

    fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    fn refuse(&mut self, node: usize, o: u16) {
        self.refused.insert((node as u32, o));
    }

    fn fresh(&self, key: &Key, node: u32, o: u16, visited: &Visited) -> bool {
        !visited.contains_key(key) && !self.refused.contains(&(node, o))
    }

    fn add_node(
        &mut self,
        i: usize,
        nodes: &[Node],
        offsets: &[Key],
        visited: &Visited,
        within: &dyn Fn(&Key) -> bool,
        dist: impl Fn(&Key) -> f64,
    ) {
        for (o, off) in offsets.iter().enumerate() {
            let key = add(&nodes[i].key, off);
            if within(&key) && self.fresh(&key, i as u32, o as u16, visited) {
                // Distances are never negative, so their bits order as they do.
                self.heap
                    .push(Reverse((dist(&key).to_bits(), i as u32, o as u16)));
            }
        }
    }

    /// Up to `count` fresh candidates, best first, as `(distance, key, parent, offset)`.
    fn take<'s>(
        &'s mut self,
        count: usize,
        nodes: &'s [Node],
        offsets: &'s [Key],
        visited: &'s Visited,
        dist: impl Fn(&Key) -> f64 + 's,
    ) -> impl Iterator<Item = (f64, Key, usize, u16)> + 's {
        let mut taken = 0;
        std::iter::from_fn(move || {
            while taken < count {
                let Reverse((_, i, o)) = self.heap.pop()?;
                let key = add(&nodes[i as usize].key, &offsets[usize::from(o)]);
                if self.fresh(&key, i, o, visited) {
                    taken += 1;
                    return Some((dist(&key), key, i as usize, o));
                }
            }
            None
        })
    }

    /// Returns what [`Frontier::take`] gave and is still fresh.
    fn put_back(&mut self, cands: &[(f64, Key, usize, u16)], visited: &Visited) {
        for &(d, key, i, o) in cands {
            if self.fresh(&key, i as u32, o, visited) {
                self.heap.push(Reverse((d.to_bits(), i as u32, o)));
            }
        }
    }
}
