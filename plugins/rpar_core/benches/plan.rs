//! Criterion benchmarks of the Class I planners side by side on the reference task: a PUMA 560
//! move through a tube of 40 spheres (radius 0.12 m) arcing between two end-effector positions.
//! Path quality and validity checks are printed once per planner before timing. `beam` is the
//! plain §3.3 search at ε on one thread (`coarse: 1`), `beam_2_threads` the same search with its
//! candidates checked on two, `beam_coarse4` coarse to fine at 4ε, `beam_default` coarse to fine
//! at the factor it picks, unguided, and `rpar_default` the search as rpar runs it by default
//! (`PlannerChoice::default()`: that, guided by the CFV, and from the goal when it runs long).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rpar_core::job::JobControl;
use rpar_core::plan::{
    BeamSearch, GravityEffort, PlanLimits, PlanProblem, Planner, PlannerChoice, RrtConnect,
    path_length, shortcut,
};
use rpar_core::scenario::reference_task;
use rpar_core::validity::{CheckSettings, Validator};

fn bench(c: &mut Criterion) {
    let (robot, a, b, cfv) =
        reference_task().unwrap_or_else(|e| panic!("the reference task cannot be built: {e}"));
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let beam = BeamSearch {
        coarse: 1,
        threads: 1,
        ..BeamSearch::default()
    };
    let beam2 = BeamSearch {
        coarse: 1,
        threads: 2,
        ..BeamSearch::default()
    };
    let default = BeamSearch {
        threads: 1,
        ..BeamSearch::default()
    };
    let coarse = BeamSearch {
        coarse: 4,
        threads: 1,
        ..BeamSearch::default()
    };
    let coarse2 = BeamSearch {
        coarse: 4,
        threads: 2,
        ..BeamSearch::default()
    };
    let rrt = RrtConnect::default();
    let rpar_default = PlannerChoice::default()
        .planner()
        .unwrap_or_else(|e| panic!("the default planner cannot be built: {e}"));
    for (label, planner) in [
        ("beam", &beam as &dyn Planner),
        ("beam_2_threads", &beam2),
        ("beam_coarse4", &coarse),
        ("beam_coarse4_2_threads", &coarse2),
        ("beam_default", &default),
        ("rpar_default", rpar_default.as_ref()),
        ("rrt-connect", &rrt),
    ] {
        let problem = PlanProblem {
            validator: &v,
            start: a,
            goal: b,
            limits: PlanLimits::default(),
            cost: &GravityEffort,
        };
        match planner.plan(&problem, &JobControl::none()) {
            Ok(out) => {
                let short = shortcut(&v, &out.waypoints);
                eprintln!(
                    "{label}: {:.2} ms, {} iterations, {} expanded, {} validity checks, {} waypoints, length {:.3} rad (shortcut {:.3} rad, {} waypoints), effort {:.2} J",
                    out.stats.planning_ms,
                    out.stats.iterations,
                    out.stats.expanded,
                    out.stats.validity_checks,
                    out.waypoints.len(),
                    out.joint_path_length,
                    path_length(&short),
                    short.len(),
                    out.effort.effort
                );
            }
            Err(e) => panic!("{label} does not plan the reference task: {e}"),
        }
        c.bench_function(&format!("plan_reference/{label}"), |bch| {
            bch.iter(|| {
                let out = planner
                    .plan(&problem, &JobControl::none())
                    .unwrap_or_else(|e| panic!("{label}: {e}"));
                black_box(out.waypoints.len())
            });
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
