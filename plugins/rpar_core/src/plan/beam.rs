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
//! Coarse to fine (an option, off by default): with `coarse = c > 1` the same search first runs
//! at `c·ε`, whose lattice holds the fine one's every `c`-th point, and then refines the coarse
//! path at `ε`: a fine search from each coarse waypoint to the next (a few iterations each,
//! since they are at most `c·ε` apart per joint), the last to the exact goal. Every node and
//! segment is checked as in the plain search, so the path is as valid; it is found in a fraction
//! of the iterations when the plain search's `ε` steps would wander along a long CFV. When the
//! coarse search finds nothing (a passage narrower than its steps), the plain search runs with
//! what is left of the limits.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, HashSet};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use serde::{Deserialize, Serialize};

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
    /// Coarse to fine: search at `coarse·ε` first, then refine at `ε` (0 or 1: the plain §3.3
    /// search).
    #[serde(default)]
    pub coarse: u32,
    /// Threads that check an iteration's candidates (0, the default: one per core; at most
    /// [`MAX_THREADS`]). The path, iterations and expansions are the same for every thread
    /// count; only the wall time and the number of checks differ (threads check a few
    /// candidates past the `k`-th valid one). Measured on two cores (BENCHMARKS.md): the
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
}

/// Serde's default for a setting that is on unless turned off.
pub(super) fn yes() -> bool {
    true
}

/// The most threads the beam search checks candidates on.
pub const MAX_THREADS: usize = 8;

/// Beam searches running in this process (each job of the window or of `rpar run` plans on its
/// own task-pool thread). While several run, a search's helper threads share the cores with the
/// others: helper `i` takes work only while `i` is less than the cores per running search, so
/// two searches on two cores run side by side on one thread each instead of four threads
/// contending for two cores. It changes who checks a candidate, never the path.
static RUNNING: AtomicUsize = AtomicUsize::new(0);

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

/// Counts one running search while it lives.
struct Running;

impl Running {
    fn start() -> Self {
        RUNNING.fetch_add(1, Ordering::Relaxed);
        Running
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        RUNNING.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Whether helper `i` (1-based; the search's own thread is 0) may take work now: always while
/// the search runs alone (it has the threads it asked for), else while `i` is less than its
/// share of the cores.
fn helper_may_work(i: usize) -> bool {
    let running = RUNNING.load(Ordering::Relaxed);
    running <= 1 || i < (cores() / running).max(1)
}

impl Default for BeamSearch {
    fn default() -> Self {
        Self {
            k: 8,
            eps: Joints::repeat(6, 0.05),
            neighbourhood: Neighbourhood::Axis,
            coarse: 0,
            threads: 0,
            backtrack: true,
        }
    }
}

/// Checks batches of candidate segments on the caller's thread and up to `workers` more. Every
/// thread takes the batch's next unchecked candidate until none is left, so the caller never
/// waits for a worker that the system has not scheduled, only for candidates a worker has in
/// hand. A batch takes tens of microseconds, about as long as waking a parked thread, so the
/// workers wait for the next one by polling (spinning, then yielding, then sleeping when the
/// search pauses), and end with the search.
struct Checker<'v, 'a> {
    v: &'v Validator<'a>,
    pool: Option<Arc<Pool>>,
    threads: usize,
}

/// What the search shares with its workers.
#[derive(Default)]
struct Pool {
    /// Incremented for each batch posted; `usize::MAX` ends the workers.
    posted: AtomicUsize,
    batch: Mutex<Arc<Batch>>,
}

/// One batch of candidate segments and its answers.
#[derive(Default)]
struct Batch {
    segs: Vec<(Joints, Joints)>,
    /// The next candidate nobody has taken.
    next: AtomicUsize,
    /// Candidates whose answer is in `ok`.
    done: AtomicUsize,
    ok: Vec<AtomicBool>,
}

impl Batch {
    /// Checks candidates until none is left untaken.
    fn work(&self, v: &Validator) {
        loop {
            let i = self.next.fetch_add(1, Ordering::Relaxed);
            let Some((a, b)) = self.segs.get(i) else {
                return;
            };
            self.ok[i].store(Checker::one(v, a, b), Ordering::Relaxed);
            self.done.fetch_add(1, Ordering::Release);
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Pool {
    /// Helper `index`'s loop: takes each posted batch's unchecked candidates while it may work
    /// ([`helper_may_work`]); the search's own thread checks whatever no helper takes.
    fn serve(&self, v: &Validator, index: usize) {
        let mut seen = 0;
        let mut polls = 0u32;
        loop {
            let posted = self.posted.load(Ordering::Acquire);
            if posted == usize::MAX {
                return;
            }
            if polls.is_multiple_of(64) && !helper_may_work(index) {
                // Benched while other searches share the cores: no spinning.
                seen = posted;
                std::thread::sleep(std::time::Duration::from_micros(200));
                continue;
            }
            if posted == seen {
                polls = polls.saturating_add(1);
                if polls < 256 {
                    std::hint::spin_loop();
                } else if polls < 4096 {
                    std::thread::yield_now();
                } else {
                    std::thread::sleep(std::time::Duration::from_micros(100));
                }
                continue;
            }
            seen = posted;
            polls = 0;
            let batch = lock(&self.batch).clone();
            batch.work(v);
        }
    }
}

impl Checker<'_, '_> {
    fn threads(&self) -> usize {
        self.threads
    }

    fn one(v: &Validator, a: &Joints, b: &Joints) -> bool {
        v.segment_from_valid_ok(a, b)
    }

    /// Whether each segment `a → b` (with `a` valid) is valid, in order. With helpers, the
    /// search's thread calls `meanwhile` after posting the batch and while it waits for a
    /// helper's last candidate, until it returns false (work of the search's own that does not
    /// depend on the answers).
    fn check(&self, segs: Vec<(Joints, Joints)>, meanwhile: &mut dyn FnMut() -> bool) -> Vec<bool> {
        let Some(pool) = self.pool.as_ref().filter(|_| segs.len() > 1) else {
            return segs.iter().map(|(a, b)| Self::one(self.v, a, b)).collect();
        };
        let n = segs.len();
        let batch = Arc::new(Batch {
            ok: (0..n).map(|_| AtomicBool::new(false)).collect(),
            segs,
            ..Batch::default()
        });
        *lock(&pool.batch) = batch.clone();
        pool.posted.fetch_add(1, Ordering::Release);
        let mut more = meanwhile();
        while more && batch.next.load(Ordering::Relaxed) < n {
            more = meanwhile();
        }
        batch.work(self.v);
        // Only candidates a worker has in hand are left; meanwhile the search works on.
        let mut polls = 0u32;
        while batch.done.load(Ordering::Acquire) < n {
            if more {
                more = meanwhile();
                continue;
            }
            polls = polls.saturating_add(1);
            if polls < 256 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        batch.ok.iter().map(|b| b.load(Ordering::Relaxed)).collect()
    }
}

impl Drop for Checker<'_, '_> {
    fn drop(&mut self) {
        if let Some(pool) = &self.pool {
            pool.posted.store(usize::MAX, Ordering::Release);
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
            self.plan_with(problem, control, checker)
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
        if self.coarse <= 1 {
            return self.plain(problem, control, checker);
        }
        let started = std::time::Instant::now();
        let v = problem.validator;
        let checks0 = v.checks();
        let n = v.robot().dof();
        let eps = self.eps_for(n)?;
        // The coarse stage stops when its beam dies: the plain search then takes over at ε,
        // where a narrow passage the coarse steps cannot enter is searched properly.
        let coarse = BeamSearch {
            eps: eps * f64::from(self.coarse),
            coarse: 0,
            backtrack: false,
            ..self.clone()
        };
        let fine = BeamSearch {
            eps,
            coarse: 0,
            ..self.clone()
        };
        let mut stats = PlanStats {
            planner: self.name(),
            ..Default::default()
        };
        let add = |stats: &mut PlanStats, s: &PlanStats| {
            stats.iterations += s.iterations;
            stats.expanded += s.expanded;
            stats.refills += s.refills;
        };
        // What is left of the limits after `stats.iterations` and the time so far.
        let left = |stats: &PlanStats| PlanLimits {
            max_iterations: problem
                .limits
                .max_iterations
                .saturating_sub(stats.iterations),
            max_time: problem.limits.max_time.saturating_sub(started.elapsed()),
        };
        let sub = |start: Joints, goal: Joints, limits: PlanLimits| PlanProblem {
            validator: v,
            start,
            goal,
            limits,
            cost: problem.cost,
        };
        let rough = match coarse.plain(problem, control, checker) {
            Ok(o) => o,
            Err(e) => {
                if matches!(e, PlanError::Cancelled { .. }) {
                    return Err(e);
                }
                // Too coarse for this CFV: the plain search, in what is left of the limits.
                if let Some(s) = e.stats() {
                    add(&mut stats, s);
                }
                let rest = sub(problem.start, problem.goal, left(&stats));
                return fine.plain(&rest, control, checker).map(|mut o| {
                    add(&mut stats, &o.stats);
                    stats.validity_checks = v.checks() - checks0;
                    stats.planning_ms = started.elapsed().as_secs_f64() * 1e3;
                    o.stats = stats;
                    o
                });
            }
        };
        add(&mut stats, &rough.stats);
        // Refine: a fine search between consecutive coarse waypoints; a piece the fine search
        // cannot do in its share keeps the coarse segment, which is valid already.
        let mut path = vec![problem.start];
        for w in rough.waypoints.windows(2) {
            let from = path[path.len() - 1];
            let piece = sub(from, w[1], left(&stats));
            match fine.plain(&piece, control, checker) {
                Ok(o) => {
                    add(&mut stats, &o.stats);
                    path.extend(o.waypoints.into_iter().skip(1));
                }
                Err(e @ PlanError::Cancelled { .. }) => return Err(e),
                Err(e) => {
                    if let Some(s) = e.stats() {
                        add(&mut stats, s);
                    }
                    if v.check_segment(&from, &w[1]).is_err() {
                        // `from` is the coarse waypoint itself, so this segment was checked
                        // by the coarse search; kept for safety all the same.
                        return Err(e);
                    }
                    path.push(w[1]);
                }
            }
        }
        stats.validity_checks = v.checks() - checks0;
        stats.planning_ms = started.elapsed().as_secs_f64() * 1e3;
        Ok(outcome(problem, path, stats))
    }
}

impl BeamSearch {
    /// How many threads check candidates: as set, or one per core; never more than `k`.
    pub fn thread_count(&self) -> usize {
        let t = if self.threads == 0 {
            std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
        } else {
            self.threads
        };
        t.clamp(1, MAX_THREADS).min(self.k.max(1))
    }

    /// Runs `f` with a checker on [`Self::thread_count`] threads, made once for the whole plan
    /// (coarse to fine runs many short searches).
    fn with_checker<R>(&self, v: &Validator, f: impl FnOnce(&Checker) -> R) -> R {
        let _running = Running::start();
        let t = self.thread_count();
        if t <= 1 {
            return f(&Checker {
                v,
                pool: None,
                threads: 1,
            });
        }
        std::thread::scope(|scope| {
            let pool = Arc::new(Pool::default());
            for i in 1..t {
                let p = pool.clone();
                scope.spawn(move || p.serve(v, i));
            }
            f(&Checker {
                v,
                pool: Some(pool),
                threads: t,
            })
        })
    }

    /// The plain §3.3 search at `ε`.
    fn plain(
        &self,
        problem: &PlanProblem,
        control: &JobControl,
        checker: &Checker,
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
        let robot = v.robot();
        let checks0 = v.checks();
        let budget = Budget::new(problem.limits);
        check_ends(problem)?;
        let (start, goal) = (problem.start, problem.goal);
        let n = robot.dof();
        let eps = self.eps_for(n)?;
        let offsets = self.offsets(n);
        let q_of = |k: &Key| Joints::from_fn(n, |j| start[j] + f64::from(k[j]) * eps[j]);
        let within = |k: &Key| robot.within_limits(&q_of(k), 0.0);
        let mut nodes = vec![Node {
            key: [0; MAX_DOF],
            q: start,
            parent: None,
            cost: 0.0,
        }];
        let mut visited = Visited::default();
        visited.insert([0; MAX_DOF], 0.0);
        let mut beam = vec![0usize];
        let mut closest = Closest {
            q: start,
            distance: dist_to_goal(&start, &goal),
        };
        let mut stats = PlanStats {
            planner: self.name(),
            ..Default::default()
        };
        let finish = |stats: &mut PlanStats| {
            stats.validity_checks = v.checks() - checks0;
            stats.planning_ms = budget.elapsed_ms();
        };
        // Candidates checked and refused, by parent and offset: the frontier leaves them out.
        let mut refused: Vec<(u32, u16)> = Vec::new();
        let mut frontier: Option<Frontier> = None;
        let mut it = 0;
        loop {
            // eq. (5), then the exact connection to the goal.
            for &b in &beam {
                let nd = &nodes[b];
                let near = (0..n).all(|j| (nd.q[j] - goal[j]).abs() <= eps[j] + 1e-12);
                if near && v.check_segment(&nd.q, &goal).is_ok() {
                    let mut path = vec![goal];
                    let mut at = Some(b);
                    while let Some(i) = at {
                        path.push(nodes[i].q);
                        at = nodes[i].parent;
                    }
                    path.reverse();
                    if path.len() >= 2 && (path[path.len() - 2] - goal).norm() == 0.0 {
                        path.pop();
                    }
                    stats.iterations = it;
                    finish(&mut stats);
                    return Ok(outcome(problem, path, stats));
                }
            }
            if let Some(err) = budget.exceeded(it, control) {
                stats.iterations = it;
                finish(&mut stats);
                return Err(err(closest, stats));
            }
            it += 1;
            // The neighbourhood of every path's latest node, in the order the beam holds it; or,
            // when every path has died, the frontier's best.
            let mut cands: Vec<(f64, Key, usize, u16)> =
                Vec::with_capacity(beam.len().max(self.k) * offsets.len());
            let refill = beam.is_empty();
            if let Some(f) = frontier.as_mut().filter(|_| refill) {
                stats.refills += 1;
                f.take(self.k * offsets.len(), &nodes, &offsets, &visited, |key| {
                    dist_to_goal(&q_of(key), &goal)
                })
                .for_each(|c| cands.push(c));
            }
            for &b in &beam {
                stats.expanded += 1;
                let bkey = nodes[b].key;
                for (o, off) in offsets.iter().enumerate() {
                    let key = add(&bkey, off);
                    let q = q_of(&key);
                    if robot.within_limits(&q, 0.0) {
                        cands.push((dist_to_goal(&q, &goal), key, b, o as u16));
                    }
                }
            }
            // Rank by dist-to-goal; at equal distance the cheaper path first, then the lattice
            // index. The path cost (an RNE per candidate) is only needed where the ranking
            // reaches: it is worked out one group of equal distance at a time (a lattice point
            // reached from several parents lies in one group), which gives the order a full
            // sort by (distance, cost, index) would, after dropping candidates no cheaper than
            // a path already at their point and keeping the cheapest of each point (the first
            // of equals in the beam's order).
            cands.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut groups = cands.chunk_by(|a, b| a.0.total_cmp(&b.0).is_eq());
            let mut ranked: Vec<(f64, f64, Key, usize, u16)> = Vec::new();
            // Ranks the next group; false when none is left. A group's ranking does not depend
            // on the checks of the groups before it (a point lies in one group only), so it
            // may run ahead while helpers check.
            let mut rank_group = |ranked: &mut Vec<(f64, f64, Key, usize, u16)>,
                                  visited: &Visited,
                                  nodes: &[Node]| {
                let Some(group) = groups.next() else {
                    return false;
                };
                let mut g: Vec<(f64, f64, Key, usize, u16)> = group
                    .iter()
                    .filter_map(|&(dist, key, b, o)| {
                        let there = visited.get(&key).copied();
                        // A point reached at no more than the parent's cost is beaten
                        // whatever the segment costs (costs are never negative, and adding
                        // one never rounds below the parent's): no RNE for it. Most
                        // candidates of a search that circles a pocket are such points.
                        if there.is_some_and(|c| c <= nodes[b].cost) {
                            return None;
                        }
                        let cost =
                            nodes[b].cost + problem.cost.segment(robot, &nodes[b].q, &q_of(&key));
                        let beaten = there.is_some_and(|c| c <= cost);
                        (!beaten).then_some((dist, cost, key, b, o))
                    })
                    .collect();
                g.sort_by(|a, b| a.2.cmp(&b.2).then(a.1.total_cmp(&b.1)));
                g.dedup_by(|later, earlier| later.2 == earlier.2);
                g.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
                ranked.extend(g);
                true
            };
            let mut next = Vec::with_capacity(self.k);
            let mut at = 0;
            // In rank order, as many candidates as paths are still wanted (at least one per
            // thread) are checked at a time, until `k` are valid: the same `k` as one by one.
            while next.len() < self.k {
                let want = (self.k - next.len()).max(checker.threads());
                while ranked.len() < at + want && rank_group(&mut ranked, &visited, &nodes) {}
                if at >= ranked.len() {
                    break;
                }
                let end = ranked.len().min(at + want);
                let segs: Vec<(Joints, Joints)> = ranked[at..end]
                    .iter()
                    .map(|c| (nodes[c.3].q, q_of(&c.2)))
                    .collect();
                // While helpers check, the next batch's candidates are ranked.
                let ahead = end + want;
                let ok = checker.check(segs.clone(), &mut || {
                    ranked.len() < ahead && rank_group(&mut ranked, &visited, &nodes)
                });
                let batch = &ranked[at..end];
                for (&(dist, cost, key, parent, o), (ok, (_, q))) in
                    batch.iter().zip(ok.into_iter().zip(segs))
                {
                    if next.len() == self.k {
                        break;
                    }
                    if !ok {
                        match frontier.as_mut() {
                            Some(f) => f.refuse(parent, o),
                            None => refused.push((parent as u32, o)),
                        }
                        continue;
                    }
                    visited.insert(key, cost);
                    nodes.push(Node {
                        key,
                        q,
                        parent: Some(parent),
                        cost,
                    });
                    next.push(nodes.len() - 1);
                    if dist < closest.distance {
                        closest = Closest { q, distance: dist };
                    }
                }
                at = end;
            }
            if let Some(f) = frontier.as_mut() {
                // What a refill took and did not check goes back; the new nodes' neighbours
                // join.
                if refill {
                    f.put_back(&cands, &visited);
                }
                for &i in &next {
                    f.add_node(i, &nodes, &offsets, &visited, &within, |key| {
                        dist_to_goal(&q_of(key), &goal)
                    });
                }
            }
            control.report(&Progress {
                iteration: it,
                best: closest.distance,
                phase: if refill {
                    "beam (from the frontier)"
                } else {
                    "beam"
                },
                ..Default::default()
            });
            if next.is_empty() {
                if self.backtrack && frontier.is_none() {
                    frontier = Some(Frontier::new(
                        std::mem::take(&mut refused),
                        &nodes,
                        &offsets,
                        &visited,
                        &within,
                        |key| dist_to_goal(&q_of(key), &goal),
                    ));
                }
                if frontier.as_ref().is_none_or(Frontier::is_empty) {
                    stats.iterations = it;
                    finish(&mut stats);
                    return Err(PlanError::BeamExhausted {
                        closest,
                        stats: Box::new(stats),
                        searched_all: frontier.is_some(),
                    });
                }
            }
            beam = next;
        }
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
