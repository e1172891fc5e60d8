//! RRT-Connect (Kuffner and LaValle 2000), the second planner: two trees grown from start and
//! goal towards random configurations, each extension checked with the same swept segment check
//! as the beam search. Seeded, so runs repeat exactly.

use serde::{Deserialize, Serialize};

use super::{
    Budget, Closest, PlanError, PlanOutcome, PlanProblem, PlanStats, Planner, check_ends,
    dist_to_goal, outcome,
};
use crate::job::{JobControl, Progress};
use crate::rng::SplitMix64;
use crate::robot::Joints;
use crate::validity::Validator;

/// RRT-Connect settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RrtConnect {
    /// Longest extension step in joint space (rad).
    pub step: f64,
    /// Random seed.
    pub seed: u64,
    /// Samples are drawn from the joint box spanned by start and goal grown by this margin (rad)
    /// on every side, clipped to the limits; a CFV painted for one move rarely needs more.
    pub margin: f64,
    /// Fraction of samples drawn from the whole joint range instead, so the search stays
    /// complete.
    pub uniform_fraction: f64,
}

impl Default for RrtConnect {
    fn default() -> Self {
        Self {
            step: 0.15,
            seed: 1,
            margin: 0.6,
            uniform_fraction: 0.1,
        }
    }
}

struct Tree {
    q: Vec<Joints>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: Joints) -> Self {
        Self {
            q: vec![root],
            parent: vec![usize::MAX],
        }
    }
    fn nearest(&self, q: &Joints) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, p) in self.q.iter().enumerate() {
            let d = (p - q).norm_squared();
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }
    fn path_to_root(&self, mut i: usize) -> Vec<Joints> {
        let mut out = Vec::new();
        while i != usize::MAX {
            out.push(self.q[i]);
            i = self.parent[i];
        }
        out
    }
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

impl RrtConnect {
    fn extend(
        &self,
        v: &Validator,
        tree: &mut Tree,
        target: &Joints,
        expanded: &mut usize,
    ) -> Extend {
        *expanded += 1;
        let n = tree.nearest(target);
        let from = tree.q[n];
        let d = target - from;
        let len = d.norm();
        // Try the full step, then shorter ones: in a thin CFV most directions leave it soon. A
        // shorter step that still reaches a sample where the last try failed is skipped
        // (reference task, 30 seeds: 7,764 → 7,469 checks on average).
        let mut found = None;
        // The point along the full step where the last try failed: a shorter step that still
        // reaches past it is not tried.
        let mut failed_at = f64::INFINITY;
        for frac in [1.0, 0.5, 0.25] {
            let step = self.step * frac;
            let (to, reached) = if len <= step {
                (*target, true)
            } else {
                (from + d * (step / len), false)
            };
            let along = (to - from).norm();
            if frac < 1.0 && along >= failed_at {
                continue;
            }
            match v.segment_from_valid_fails_at(&from, &to) {
                Ok(_) => {
                    found = Some((to, reached));
                    break;
                }
                Err(s) => failed_at = s * along,
            }
        }
        let Some((to, reached)) = found else {
            return Extend::Trapped;
        };
        tree.q.push(to);
        tree.parent.push(n);
        let i = tree.q.len() - 1;
        if reached {
            Extend::Reached(i)
        } else {
            Extend::Advanced(i)
        }
    }
}

impl Planner for RrtConnect {
    fn name(&self) -> &'static str {
        "rrt-connect"
    }

    fn plan(&self, problem: &PlanProblem, control: &JobControl) -> Result<PlanOutcome, PlanError> {
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(PlanError::Settings {
                message: "the RRT step must be a positive angle in radians".into(),
            });
        }
        let v = problem.validator;
        let robot = v.robot();
        let checks0 = v.checks();
        let budget = Budget::new(problem.limits);
        check_ends(problem)?;
        let (lo, hi) = robot.limits();
        let m = self.margin.max(0.0);
        let blo = Joints::from_fn(robot.dof(), |j| {
            (problem.start[j].min(problem.goal[j]) - m).max(lo[j])
        });
        let bhi = Joints::from_fn(robot.dof(), |j| {
            (problem.start[j].max(problem.goal[j]) + m).min(hi[j])
        });
        let mut rng = SplitMix64::new(self.seed);
        let mut a = Tree::new(problem.start);
        let mut b = Tree::new(problem.goal);
        let mut a_is_start = true;
        let mut stats = PlanStats {
            planner: self.name(),
            threads: 1,
            ..Default::default()
        };
        let mut closest = Closest {
            q: problem.start,
            distance: dist_to_goal(&problem.start, &problem.goal),
        };
        // The direct connection first.
        if v.check_segment_from_valid(&problem.start, &problem.goal)
            .is_ok()
        {
            stats.validity_checks = v.checks() - checks0;
            stats.planning_ms = budget.elapsed_ms();
            return Ok(outcome(problem, vec![problem.start, problem.goal], stats));
        }
        let mut it = 0;
        loop {
            if let Some(err) = budget.exceeded(it, control) {
                stats.iterations = it;
                stats.validity_checks = v.checks() - checks0;
                stats.planning_ms = budget.elapsed_ms();
                return Err(err(closest, stats));
            }
            it += 1;
            let sample = if rng.unit() < self.uniform_fraction {
                Joints::from_fn(robot.dof(), |j| rng.range(lo[j], hi[j]))
            } else {
                Joints::from_fn(robot.dof(), |j| rng.range(blo[j], bhi[j]))
            };
            if let Extend::Advanced(i) | Extend::Reached(i) =
                self.extend(v, &mut a, &sample, &mut stats.expanded)
            {
                let q_new = a.q[i];
                if a_is_start {
                    let d = dist_to_goal(&q_new, &problem.goal);
                    if d < closest.distance {
                        closest = Closest {
                            q: q_new,
                            distance: d,
                        };
                    }
                }
                // Connect: extend the other tree towards q_new until reached or trapped.
                loop {
                    match self.extend(v, &mut b, &q_new, &mut stats.expanded) {
                        Extend::Trapped => break,
                        Extend::Advanced(_) => {}
                        Extend::Reached(j) => {
                            let mut from_a = a.path_to_root(i);
                            from_a.reverse();
                            let from_b = b.path_to_root(j);
                            from_a.extend(from_b.into_iter().skip(1));
                            if !a_is_start {
                                from_a.reverse();
                            }
                            stats.iterations = it;
                            stats.validity_checks = v.checks() - checks0;
                            stats.planning_ms = budget.elapsed_ms();
                            return Ok(outcome(problem, from_a, stats));
                        }
                    }
                }
            }
            std::mem::swap(&mut a, &mut b);
            a_is_start = !a_is_start;
            if it % 16 == 0 {
                control.report(&Progress {
                    iteration: it,
                    best: closest.distance,
                    phase: "rrt-connect",
                    ..Default::default()
                });
            }
        }
    }
}
