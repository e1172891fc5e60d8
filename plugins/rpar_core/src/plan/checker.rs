//! The beam search's candidate checker: the segments of one iteration's batch checked on the
//! search's own thread and up to [`MAX_THREADS`]` − 1` helpers, the answers in the batch's
//! order, so the search decides exactly as on one thread.
//!
//! Why hand-written workers and not a pool from a crate: a batch holds a few to a few dozen
//! segment checks and takes tens of microseconds, about as long as waking a parked thread, and
//! a plan runs thousands of batches. Waking threads per batch (`std::thread::scope` per batch,
//! or a work-stealing pool's `join`/`scope`) costs that wake-up every time; these helpers live
//! for the whole plan and poll for the next batch (spin, then yield, then sleep), so a batch
//! starts on every thread at once. Measured on two cores (BENCHMARKS.md): Fig. 15's table leg
//! 3.4–3.8 s on one thread, 2.7 s with one helper polling. The process-wide count of running
//! searches benches a helper while other searches share the cores, so two plans on two cores
//! run side by side on one thread each rather than four threads fighting for two cores.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::robot::Joints;
use crate::validity::Validator;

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

/// Checks batches of candidate segments on the caller's thread and up to `workers` more. Every
/// thread takes the batch's next unchecked candidate until none is left, so the caller never
/// waits for a worker that the system has not scheduled, only for candidates a worker has in
/// hand. A batch takes tens of microseconds, about as long as waking a parked thread, so the
/// workers wait for the next one by polling (spinning, then yielding, then sleeping when the
/// search pauses), and end with the search.
pub(super) struct Checker<'v, 'a> {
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
    pub(super) fn threads(&self) -> usize {
        self.threads
    }

    fn one(v: &Validator, a: &Joints, b: &Joints) -> bool {
        v.segment_from_valid_ok(a, b)
    }

    /// Whether each segment `a → b` (with `a` valid) is valid, in order. With helpers, the
    /// search's thread calls `meanwhile` after posting the batch and while it waits for a
    /// helper's last candidate, until it returns false (work of the search's own that does not
    /// depend on the answers).
    pub(super) fn check(
        &self,
        segs: Vec<(Joints, Joints)>,
        meanwhile: &mut dyn FnMut() -> bool,
    ) -> Vec<bool> {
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

impl<'v, 'a> Checker<'v, 'a> {
    /// Runs `f` with a checker on `threads` threads (the caller's and `threads − 1` helpers,
    /// which end when `f` returns), counting one running search meanwhile.
    pub(super) fn scoped<R>(
        v: &'v Validator<'a>,
        threads: usize,
        f: impl FnOnce(&Checker) -> R,
    ) -> R {
        let _running = Running::start();
        if threads <= 1 {
            return f(&Checker {
                v,
                pool: None,
                threads: 1,
            });
        }
        std::thread::scope(|scope| {
            let pool = Arc::new(Pool::default());
            for i in 1..threads {
                let p = pool.clone();
                scope.spawn(move || p.serve(v, i));
            }
            f(&Checker {
                v,
                pool: Some(pool),
                threads,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cfv::{Cfv, Sphere};
    use crate::rng::SplitMix64;
    use crate::validity::CheckSettings;

    /// The two tests count running searches: one at a time.
    static SERIAL: Mutex<()> = Mutex::new(());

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

    #[test]
    fn every_thread_count_gives_the_answers_of_one_by_one_in_order() {
        let _serial = lock(&SERIAL);
        let (robot, start, _, cfv) = crate::scenario::reference_task().expect("task");
        let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
        let mut rng = SplitMix64::new(5);
        let segs = batch(&v, &mut rng, &start);
        let truth: Vec<bool> = segs
            .iter()
            .map(|(a, b)| v.segment_from_valid_ok(a, b))
            .collect();
        assert!(truth.iter().any(|ok| *ok) && truth.iter().any(|ok| !*ok));
        for threads in 1..=4 {
            // Fresh validators: none inherits another run's remembered checks.
            let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
            let mut calls = 0;
            let answers = Checker::scoped(&v, threads, |c| {
                assert_eq!(c.threads(), threads);
                // Several batches through the same helpers, with work meanwhile.
                let mut all = Vec::new();
                for chunk in segs.chunks(7) {
                    all.extend(c.check(chunk.to_vec(), &mut || {
                        calls += 1;
                        calls % 3 != 0
                    }));
                }
                all
            });
            assert_eq!(answers, truth, "{threads} threads");
        }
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

    #[test]
    fn helpers_are_benched_while_other_searches_share_the_cores() {
        let _serial = lock(&SERIAL);
        // A CFV far from the arm: every segment is refused, quickly.
        let (robot, _, _, _) = crate::scenario::reference_task().expect("task");
        let cfv = Cfv::from_spheres(vec![Sphere {
            center: nalgebra::Vector3::new(5.0, 5.0, 5.0),
            radius: 0.1,
            stroke: 0,
        }]);
        let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
        let q = Joints::zeros(6);
        let before = RUNNING.load(Ordering::Relaxed);
        Checker::scoped(&v, 2, |c| {
            assert!(RUNNING.load(Ordering::Relaxed) > before);
            // Alone, helper 1 works; with as many searches as cores, only the search's own
            // thread does.
            let n = cores();
            let running = RUNNING.load(Ordering::Relaxed);
            assert_eq!(helper_may_work(1), running <= 1 || 1 < (n / running).max(1));
            assert_eq!(c.check(vec![(q, q); 5], &mut || false), vec![false; 5]);
        });
        assert_eq!(
            RUNNING.load(Ordering::Relaxed),
            before,
            "the count ends with the search"
        );
    }
}
