//! The default search from the goal too, when the forward search runs long. A beam that ranks
//! by the distance to the goal can circle a pocket near the goal for thousands of iterations
//! that the same search from the goal leaves at once (the KR 6's Fig. 15 table leg: 6,242
//! iterations forward, 73 from the goal; guided by the CFV, 500 forward and 149 from the goal;
//! BENCHMARKS.md).
//!
//! The forward search runs as before. Once it has run [`STAGGER`] iterations without a path,
//! the same search starts from the goal on a thread of its own, checking on that one thread, so
//! it needs nothing of the pool the forward search may be using whole and waiting for it takes
//! no other work on. It runs at most [`REVERSE_MAX`] iterations. The path kept is decided by iterations alone, as if the search from the goal had
//! started at the forward search's [`STAGGER`]th iteration: it wins when `STAGGER + n_reverse <
//! n_forward`. So the answer does not depend on which search finishes first in time, and each
//! search stops as soon as it can no longer win. A leg the forward search plans within
//! [`STAGGER`] iterations is planned by it alone. A path found from the goal is
//! reversed: each of its segments was checked as it stands, so it is as valid the other way.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::{PlanError, PlanOutcome, PlanProblem, Planner, outcome};
use crate::job::{JobControl, Progress};

/// Forward iterations before the search from the goal starts. Guided by the CFV
/// ([`super::Guide`]), the case studies' legs on every arm take 41–500 iterations (the grid of
/// `tests/suite/grid.rs`), so the search from the goal starts early: at 250 the KR 6's Fig. 15
/// table leg, which it plans in 149, took 332 ms; at 50, 215 ms (release, BENCHMARKS.md).
pub const STAGGER: usize = 50;

/// The most iterations the search from the goal runs.
pub const REVERSE_MAX: usize = 1_000;

/// A search from both ends (see the module docs): `forward` from the start, `reverse` the same
/// search on one thread (so that it needs nothing of the pool, which the forward search may be
/// using whole) from the goal.
pub struct BothEnds<P> {
    /// The search from the start.
    pub forward: P,
    /// The same search, from the goal, on one thread.
    pub reverse: P,
}

impl<P: Planner> Planner for BothEnds<P> {
    fn name(&self) -> &'static str {
        self.forward.name()
    }

    fn plan(&self, problem: &PlanProblem, control: &JobControl) -> Result<PlanOutcome, PlanError> {
        let started = std::time::Instant::now();
        let checks0 = problem.validator.checks();
        let (best_f, best_r) = (AtomicUsize::new(usize::MAX), AtomicUsize::new(usize::MAX));
        let (stop_f, stop_r) = (AtomicBool::new(false), AtomicBool::new(false));
        let launched = AtomicBool::new(false);
        let found: Mutex<Option<PlanOutcome>> = Mutex::new(None);
        let reverse = PlanProblem {
            validator: problem.validator,
            start: problem.goal,
            goal: problem.start,
            limits: problem.limits,
            cost: problem.cost,
        };
        let reverse_progress = |p: &Progress| {
            if control.cancelled()
                || p.iteration >= REVERSE_MAX
                || p.iteration + STAGGER >= best_f.load(Ordering::Relaxed)
            {
                stop_r.store(true, Ordering::Relaxed);
            }
        };
        let run_reverse = || {
            let own = JobControl {
                cancel: Some(&stop_r),
                progress: Some(&reverse_progress),
            };
            if let Ok(r) = self.reverse.plan(&reverse, &own)
                && r.stats.iterations <= REVERSE_MAX
            {
                best_r.store(r.stats.iterations, Ordering::Relaxed);
                if let Ok(mut f) = found.lock() {
                    *f = Some(r);
                }
            }
        };
        // The search from the goal gets its own thread, started from the forward search's own
        // progress at its STAGGER-th iteration; it uses no pool thread, so waiting for it
        // neither blocks the pool's work nor takes other work on meanwhile.
        let f = std::thread::scope(|s| {
            let forward_progress = |p: &Progress| {
                if p.iteration >= STAGGER && !launched.swap(true, Ordering::Relaxed) {
                    s.spawn(&run_reverse);
                }
                if control.cancelled()
                    || p.iteration > best_r.load(Ordering::Relaxed).saturating_add(STAGGER)
                {
                    stop_f.store(true, Ordering::Relaxed);
                }
                control.report(p);
            };
            let own = JobControl {
                cancel: Some(&stop_f),
                progress: Some(&forward_progress),
            };
            let f = self.forward.plan(problem, &own);
            // A forward path bounds the search from the goal; without one it runs on to its
            // own limit.
            if let Ok(o) = &f {
                best_f.store(o.stats.iterations, Ordering::Relaxed);
            }
            f
        });
        let r = found.into_inner().ok().flatten();
        let threads = match &f {
            Ok(o) => o.stats.threads,
            Err(e) => e.stats().map_or(1, |s| s.threads.max(1)),
        };
        let mut kept = match (f, r) {
            (Ok(f), Some(r)) if r.stats.iterations + STAGGER < f.stats.iterations => {
                from_goal(problem, r)
            }
            (Ok(f), _) => f,
            (Err(_), Some(r)) => from_goal(problem, r),
            (Err(mut e), None) => {
                // Both searches' checks and the whole wait, as for a path found.
                if let Some((_, s)) = e.searched_mut() {
                    s.validity_checks = problem.validator.checks().saturating_sub(checks0);
                    s.planning_ms = started.elapsed().as_secs_f64() * 1e3;
                }
                return Err(e);
            }
        };
        // The threads are the forward search's, as set; the search from the goal has one.
        kept.stats.threads = threads;
        kept.stats.validity_checks = problem.validator.checks().saturating_sub(checks0);
        kept.stats.planning_ms = started.elapsed().as_secs_f64() * 1e3;
        Ok(kept)
    }
}

/// A path found from the goal back, as a path from the start.
fn from_goal(problem: &PlanProblem, o: PlanOutcome) -> PlanOutcome {
    let mut waypoints = o.waypoints;
    waypoints.reverse();
    let mut stats = o.stats;
    stats.from_goal = true;
    outcome(problem, waypoints, stats)
}
