//! The beam search's candidate checker: the segments of one iteration's batch checked on the
//! work-stealing pool (`rayon`), the answers in the batch's order, so the search decides exactly
//! as on one thread.
//!
//! The search runs on a worker of the pool (moved there by [`Checker::scoped`] when it is not
//! on one already), so a batch is a `join` onto that worker's own deque: its checks are stolen
//! by the pool's idle workers while the search's own thread ranks the next batch, then helps
//! with whatever is left. Searches side by side (a comparison's candidates, a placement's
//! cells, the window's jobs) share the pool's threads by work stealing: nothing counts them.

use rayon::prelude::*;

use crate::robot::Joints;
use crate::validity::Validator;

/// The most threads the beam search checks candidates on.
pub const MAX_THREADS: usize = 8;

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

/// The environment variable that sets how many threads rpar plans on where a setting leaves it
/// to rpar (a search's `threads: 0`, `rpar compare --jobs 0`): a whole number, 1 or more. Unset,
/// one per core. For a machine shared with other work, such as a test harness that already runs
/// one test per core.
pub const THREADS_VAR: &str = "RPAR_THREADS";

/// A value of [`THREADS_VAR`] that is not a thread count.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{THREADS_VAR}={value:?}: expected a whole number of threads, 1 or more")]
pub struct ThreadsVarError {
    /// The variable's value.
    pub value: String,
}

/// The thread count a value of [`THREADS_VAR`] gives (`None`: the variable is unset).
pub fn threads_from_var(value: Option<&str>) -> Result<Option<usize>, ThreadsVarError> {
    let Some(value) = value else {
        return Ok(None);
    };
    match value.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(Some(n)),
        _ => Err(ThreadsVarError {
            value: value.to_string(),
        }),
    }
}

/// The threads to use where a setting leaves it to rpar: [`THREADS_VAR`]'s, or one per core
/// (also when the variable holds no thread count; `rpar` refuses such a value at its start).
pub fn default_threads() -> usize {
    let var = std::env::var(THREADS_VAR).ok();
    threads_from_var(var.as_deref())
        .ok()
        .flatten()
        .unwrap_or_else(cores)
}

/// Checks batches of candidate segments: on the caller's thread alone for one thread, else on
/// the pool while the caller works on (see the module's text).
pub(super) struct Checker<'v, 'a> {
    v: &'v Validator<'a>,
    threads: usize,
}

impl Checker<'_, '_> {
    pub(super) fn threads(&self) -> usize {
        self.threads
    }

    fn one(v: &Validator, a: &Joints, b: &Joints) -> bool {
        v.segment_from_valid_ok(a, b)
    }

    /// Whether each segment `a → b` (with `a` valid) is valid, in order. On more than one
    /// thread, the caller's thread calls `meanwhile` until it returns false while the pool
    /// checks (work of the search's own that does not depend on the answers).
    pub(super) fn check(
        &self,
        segs: Vec<(Joints, Joints)>,
        meanwhile: &mut (dyn FnMut() -> bool + Send),
    ) -> Vec<bool> {
        if self.threads <= 1 || segs.len() <= 1 {
            return segs.iter().map(|(a, b)| Self::one(self.v, a, b)).collect();
        }
        let v = self.v;
        let ((), ok) = rayon::join(
            || while meanwhile() {},
            || {
                segs.par_iter()
                    .with_max_len(1)
                    .map(|(a, b)| Self::one(v, a, b))
                    .collect()
            },
        );
        ok
    }
}

impl<'v, 'a> Checker<'v, 'a> {
    /// Runs `f` with a checker on `threads` threads: on one, here; on more, with the search on
    /// a worker of the current pool (the global one unless the caller installed another).
    pub(super) fn scoped<R: Send>(
        v: &'v Validator<'a>,
        threads: usize,
        f: impl FnOnce(&Checker) -> R + Send,
    ) -> R {
        let checker = Checker {
            v,
            threads: threads.max(1),
        };
        if checker.threads <= 1 || rayon::current_thread_index().is_some() {
            return f(&checker);
        }
        rayon::scope(|_| f(&checker))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::validity::CheckSettings;

    /// Segments from valid configurations of the reference task, some leaving the CFV.
    fn batch(v: &Validator, rng: &mut SplitMix64, start: &Joints) -> Vec<(Joints, Joints)> {
        let mut out = Vec::new();
        while out.len() < 40 {
            let a = start.map(|x| x + rng.range(-0.15, 0.15));
            if v.check(&a).is_err() {
                continue;
            }
            let b = a.map(|x| x + rng.range(-0.3, 0.3));
            out.push((a, b));
        }
        out
    }

    /// Every thread count, on pools of one to three threads and nested two deep (searches side
    /// by side inside a parallel loop), gives the answers of one by one, in order, with the
    /// work meanwhile done.
    #[test]
    fn every_thread_count_gives_the_answers_of_one_by_one_in_order() {
        let (robot, start, _, cfv) = crate::scenario::reference_task().expect("task");
        let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
        let mut rng = SplitMix64::new(5);
        let segs = batch(&v, &mut rng, &start);
        let truth: Vec<bool> = segs
            .iter()
            .map(|(a, b)| v.segment_from_valid_ok(a, b))
            .collect();
        assert!(truth.iter().any(|ok| *ok) && truth.iter().any(|ok| !*ok));
        let run = |threads: usize| {
            // Fresh validators: none inherits another run's remembered checks.
            let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
            let mut calls = 0;
            let answers = Checker::scoped(&v, threads, |c| {
                assert_eq!(c.threads(), threads);
                // Several batches through the same checker, with work meanwhile.
                let mut all = Vec::new();
                for chunk in segs.chunks(7) {
                    all.extend(c.check(chunk.to_vec(), &mut || {
                        calls += 1;
                        calls % 3 != 0
                    }));
                }
                all
            });
            if threads > 1 {
                assert!(calls > 0, "the work meanwhile was done");
            }
            answers
        };
        for pool_threads in 1..=3 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(pool_threads)
                .build()
                .expect("pool");
            pool.install(|| {
                for threads in 1..=4 {
                    assert_eq!(
                        run(threads),
                        truth,
                        "{threads} threads, pool of {pool_threads}"
                    );
                }
                let side_by_side: Vec<Vec<bool>> = (1..=4).into_par_iter().map(&run).collect();
                for (t, answers) in side_by_side.iter().enumerate() {
                    assert_eq!(*answers, truth, "side by side, {} threads", t + 1);
                }
            });
        }
        // Outside any pool: the search moves onto the global pool's workers.
        assert_eq!(run(2), truth);
    }

    #[test]
    fn the_threads_variable_is_a_count_of_one_or_more() {
        assert_eq!(threads_from_var(None), Ok(None));
        assert_eq!(threads_from_var(Some("1")), Ok(Some(1)));
        assert_eq!(threads_from_var(Some(" 3 ")), Ok(Some(3)));
        for bad in ["0", "-1", "two", "", "1.5"] {
            let e = threads_from_var(Some(bad)).expect_err(bad);
            assert!(e.to_string().starts_with("RPAR_THREADS="), "{e}");
            assert!(e.to_string().contains("1 or more"), "{e}");
        }
    }
}
