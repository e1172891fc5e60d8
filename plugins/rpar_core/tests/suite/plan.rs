//! Class I planners against independent truth: every path re-checked waypoint by waypoint and
//! densely resampled with the CFV module's check, limits honoured, exact goals, straight
//! segments found, gaps reported as failures, the cheaper of two meeting branches kept, and
//! time parameterisation checked by finite differences.

use std::sync::atomic::AtomicBool;

use nalgebra::Vector3;
use rpar_core::cfv::{Cfv, ContainSettings, Sphere};
use rpar_core::job::JobControl;
use rpar_core::plan::{
    BeamSearch, GravityEffort, JointDistance, Neighbourhood, PathCost, PlanError, PlanLimits,
    PlanProblem, Planner, RrtConnect, min_duration, path_duration, plan_sequence, refine, shortcut,
    smooth, time_parameterise,
};
use rpar_core::scenario::{arc_tube, reference_task};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{Joints, RobotModel};

/// Dense re-check of a path with the CFV module directly (not through the validator).
fn assert_path_inside(robot: &RobotModel, cfv: &Cfv, path: &[Joints]) {
    let ee = &robot.end_effector;
    let settings = ContainSettings::default();
    for w in path.windows(2) {
        for k in 0..=50 {
            let q = w[0] + (w[1] - w[0]) * (k as f64 / 50.0);
            assert!(robot.within_limits(&q, 1e-12), "limits at {q:?}");
            let c = cfv.contains_cylinder(
                &robot.end_effector_pose(&q),
                ee.radius,
                ee.length,
                &settings,
            );
            assert!(
                c.inside,
                "the cylinder leaves the CFV at {q:?} (clearance {})",
                c.clearance
            );
        }
    }
}

fn problem<'a>(
    v: &'a Validator<'a>,
    start: Joints,
    goal: Joints,
    cost: &'a dyn PathCost,
) -> PlanProblem<'a> {
    PlanProblem {
        validator: v,
        start,
        goal,
        limits: PlanLimits::default(),
        cost,
    }
}

#[test]
fn both_planners_solve_the_reference_task_inside_the_cfv() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let beam = BeamSearch::default();
    let rrt = RrtConnect::default();
    for planner in [&beam as &dyn Planner, &rrt] {
        let out = planner
            .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
            .expect("a path");
        let p = &out.waypoints;
        assert_eq!(p.first(), Some(&a));
        assert_eq!(
            p.last(),
            Some(&b),
            "{}: ends exactly at the goal",
            planner.name()
        );
        assert_path_inside(&robot, &cfv, p);
        assert!(out.stats.validity_checks > 0 && out.stats.expanded > 0);
        assert!(out.effort.effort > 0.0 && out.joint_path_length >= (b - a).norm() - 1e-12);
        // Post-processing keeps validity and never lengthens.
        let short = shortcut(&v, p);
        assert!(rpar_core::plan::path_length(&short) <= out.joint_path_length + 1e-12);
        assert_path_inside(&robot, &cfv, &short);
        let smooth_p = smooth(&v, &short, 3, 0.25);
        assert!(
            rpar_core::plan::path_length(&smooth_p) <= rpar_core::plan::path_length(&short) + 1e-12
        );
        assert_path_inside(&robot, &cfv, &smooth_p);
        assert_eq!(smooth_p.last(), Some(&b));
        // Every segment also passes the validator's own (conservative) segment check.
        for path in [p, &short, &smooth_p] {
            assert!(
                path.windows(2)
                    .all(|w| v.check_segment(&w[0], &w[1]).is_ok()),
                "{}",
                planner.name()
            );
        }
    }
}

#[test]
fn the_straight_segment_is_found_when_it_is_valid() {
    let robot = RobotModel::load("puma560").expect("puma");
    let a = Joints::from([0.0, 0.6, -2.2, 0.0, -0.5, 0.0]);
    let b = Joints::from([0.5, 0.5, -2.0, 0.2, -0.7, 0.3]);
    // A straight tube along the straight joint-space path.
    let cfv = arc_tube(&robot, &a, &b, 2, 0.12, 0.0, Vector3::z());
    let mut spheres = Vec::new();
    for i in 0..=40 {
        let q = a + (b - a) * (i as f64 / 40.0);
        spheres.push(Sphere {
            center: rpar_core::scenario::end_effector_centre(&robot, &q),
            radius: 0.12,
            stroke: 0,
        });
    }
    let cfv = Cfv::from_spheres([cfv.spheres().to_vec(), spheres].concat());
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    assert!(v.check_segment(&a, &b).is_ok());
    let beam = BeamSearch::default();
    let out = beam
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("path");
    // Beam steps follow the lattice towards the goal; shortcutting recovers the straight line.
    let short = shortcut(&v, &out.waypoints);
    assert_eq!(short, vec![a, b]);
    let rrt = RrtConnect::default()
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("path");
    assert_eq!(
        rrt.waypoints,
        vec![a, b],
        "RRT-Connect tries the direct segment first"
    );
}

#[test]
fn a_gap_in_the_cfv_is_reported_not_bridged() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let n = cfv.len();
    let gapped: Vec<Sphere> = cfv
        .spheres()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i < n * 2 / 5 || *i > n * 3 / 5)
        .map(|(_, s)| *s)
        .collect();
    let cfv = Cfv::from_spheres(gapped);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let limits = PlanLimits {
        max_iterations: 3000,
        max_time: std::time::Duration::from_secs(20),
    };
    let beam = BeamSearch::default();
    match beam.plan(
        &PlanProblem {
            validator: &v,
            start: a,
            goal: b,
            limits,
            cost: &GravityEffort,
        },
        &JobControl::none(),
    ) {
        Err(
            PlanError::BeamExhausted { closest, .. }
            | PlanError::IterationLimit { closest, .. }
            | PlanError::TimeLimit { closest, .. },
        ) => {
            assert!(closest.distance > 0.0);
            assert!(
                v.check(&closest.q).is_ok(),
                "the closest approach is a valid configuration"
            );
        }
        other => panic!("expected a failure, got {other:?}"),
    }
    let rrt = RrtConnect::default();
    let limits = PlanLimits {
        max_iterations: 1500,
        max_time: std::time::Duration::from_secs(20),
    };
    assert!(
        rrt.plan(
            &PlanProblem {
                validator: &v,
                start: a,
                goal: b,
                limits,
                cost: &GravityEffort
            },
            &JobControl::none()
        )
        .is_err()
    );
}

#[test]
fn invalid_start_and_goal_say_which_and_why() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let outside = Joints::from([2.0, 0.3, -0.5, 0.0, 0.5, 0.0]);
    let beam = BeamSearch::default();
    let e = beam
        .plan(
            &problem(&v, outside, b, &GravityEffort),
            &JobControl::none(),
        )
        .expect_err("start");
    assert!(matches!(e, PlanError::StartInvalid { .. }), "{e}");
    assert!(
        e.to_string().contains("end_effector"),
        "names the part: {e}"
    );
    let past = Joints::from([0.0, 0.6, -2.2, 0.0, 2.0, 0.0]);
    let e = beam
        .plan(&problem(&v, a, past, &GravityEffort), &JobControl::none())
        .expect_err("goal");
    assert!(
        matches!(e, PlanError::GoalInvalid { .. }) && e.to_string().contains("joint 5"),
        "{e}"
    );
}

/// A cost that makes moving joint 2 expensive while joint 1 is still at its start value.
struct Asymmetric {
    q1_start: f64,
}

impl PathCost for Asymmetric {
    fn segment(&self, _robot: &RobotModel, a: &Joints, b: &Joints) -> f64 {
        let d = (b - a).abs();
        let j2_weight = if (a[0] - self.q1_start).abs() < 1e-12 {
            10.0
        } else {
            1.0
        };
        d[0] + j2_weight * d[1] + d.as_slice()[2..6].iter().sum::<f64>()
    }
}

#[test]
fn where_two_branches_meet_the_cheaper_is_kept() {
    // Start and goal differ by ε in joints 1 and 2 only, in a huge ball, so the two branches
    // "joint 1 first" and "joint 2 first" both reach the goal lattice point (ε, ε).
    let robot = RobotModel::load("puma560").expect("puma");
    let start = robot.home;
    let eps = 0.05;
    let mut goal = start;
    goal[0] += 2.0 * eps;
    goal[1] += 2.0 * eps;
    let c = rpar_core::scenario::end_effector_centre(&robot, &start);
    let cfv = Cfv::from_spheres(vec![Sphere {
        center: c,
        radius: 2.0,
        stroke: 0,
    }]);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let cost = Asymmetric { q1_start: start[0] };
    let beam = BeamSearch {
        k: 4,
        eps: Joints::repeat(6, eps),
        neighbourhood: Neighbourhood::Axis,
        coarse: 1,
        fine: true,
        threads: 1,
        backtrack: true,
        guide: 0.0,
    };
    let out = beam
        .plan(&problem(&v, start, goal, &cost), &JobControl::none())
        .expect("path");
    // Independent truth: enumerate the monotone lattice paths to the goal and their costs.
    let step = |q: Joints, j: usize| {
        let mut n = q;
        n[j] += eps;
        n
    };
    let mut best = f64::INFINITY;
    for order in [
        [0, 0, 1, 1],
        [0, 1, 0, 1],
        [0, 1, 1, 0],
        [1, 0, 0, 1],
        [1, 0, 1, 0],
        [1, 1, 0, 0],
    ] {
        let mut q = start;
        let mut c = 0.0;
        for j in order {
            let n = step(q, j);
            c += cost.segment(&robot, &q, &n);
            q = n;
        }
        best = best.min(c);
    }
    assert!(
        (out.cost - best).abs() < 1e-12,
        "kept cost {} vs cheapest {best}",
        out.cost
    );
    // The cheapest moves joint 1 first.
    assert!(
        (out.waypoints[1][0] - start[0] - eps).abs() < 1e-12,
        "{:?}",
        out.waypoints[1]
    );
}

#[test]
fn the_full_neighbourhood_also_plans_and_the_search_repeats_exactly() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let beam = BeamSearch {
        k: 4,
        eps: Joints::repeat(6, 0.08),
        neighbourhood: Neighbourhood::Full,
        coarse: 1,
        fine: true,
        threads: 1,
        backtrack: true,
        guide: 0.0,
    };
    let one = beam
        .plan(&problem(&v, a, b, &JointDistance), &JobControl::none())
        .expect("path");
    let two = beam
        .plan(&problem(&v, a, b, &JointDistance), &JobControl::none())
        .expect("path");
    assert_eq!(one.waypoints, two.waypoints);
    assert_path_inside(&robot, &cfv, &one.waypoints);
}

#[test]
fn sequential_tasks_chain_legs_and_cancel_stops() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    // The intermediate goal: the middle node of a planned path from a to b, valid by
    // construction, so the two-leg case is always checked.
    let direct = BeamSearch::default()
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("the reference task plans");
    assert!(direct.waypoints.len() >= 3, "a path with a middle node");
    let mid = direct.waypoints[direct.waypoints.len() / 2];
    assert!(v.check(&mid).is_ok(), "a path's node is valid");
    assert!(mid != a && mid != b);
    let legs = plan_sequence(
        &BeamSearch::default(),
        &v,
        &[a, mid, b],
        PlanLimits::default(),
        &GravityEffort,
        &JobControl::none(),
    )
    .expect("two legs");
    assert_eq!(legs.len(), 2);
    assert_eq!(legs[0].waypoints.first(), Some(&a));
    assert_eq!(legs[0].waypoints.last(), Some(&mid));
    assert_eq!(legs[1].waypoints.first(), Some(&mid));
    assert_eq!(legs[1].waypoints.last(), Some(&b));
    for leg in &legs {
        assert_path_inside(&robot, &cfv, &leg.waypoints);
    }
    let cancel = AtomicBool::new(true);
    let control = JobControl {
        cancel: Some(&cancel),
        progress: None,
    };
    let e = BeamSearch::default()
        .plan(&problem(&v, a, b, &GravityEffort), &control)
        .expect_err("cancelled");
    assert!(matches!(e, PlanError::Cancelled { .. }), "{e}");
}

/// The refinement of a shortcut path keeps its ends and waypoint count, never raises effort plus
/// cycle time (each relative to where it starts), and stays inside the CFV by the dense oracle.
/// Started from the plain beam's path on the reference task, it lowers them.
#[test]
fn refining_waypoints_lowers_effort_and_cycle_time_and_stays_inside() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let beam = BeamSearch {
        coarse: 1,
        ..BeamSearch::default()
    };
    let out = beam
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("a path");
    let short = smooth(&v, &shortcut(&v, &out.waypoints), 2, 0.25);
    let short = shortcut(&v, &short);
    assert!(short.len() > 2, "the reference task's path bends");
    let measure = |p: &[Joints]| {
        (
            rpar_core::dynamics::path_effort(&robot, p).effort,
            path_duration(&robot, p, 1.0),
        )
    };
    let (e0, t0) = measure(&short);
    let fine = refine(&v, &short, 1.0, 400);
    assert!(fine.len() <= short.len());
    assert_eq!((fine.first(), fine.last()), (Some(&a), Some(&b)));
    let (e1, t1) = measure(&fine);
    assert!(
        e1 / e0 + t1 / t0 < 2.0 - 1e-6,
        "effort {e0:.3} → {e1:.3} J, cycle {t0:.3} → {t1:.3} s"
    );
    assert_path_inside(&robot, &cfv, &fine);
    // With no budget it changes nothing.
    assert_eq!(refine(&v, &short, 1.0, 0), short);
}

/// A waypoint the refinement moves onto its neighbour is dropped: a stop of no length takes no
/// time, and a robot program's waypoint times must increase. Half a degree of base turn from
/// the start, on the way to ten degrees, costs a stop that collapsing it onto the start saves.
#[test]
fn a_waypoint_refined_onto_its_neighbour_is_dropped() {
    let robot = RobotModel::load("puma560").expect("puma");
    let a = robot.home;
    let (mut b, mut c) = (a, a);
    b[0] += 0.5f64.to_radians();
    c[0] += 10f64.to_radians();
    let cfv = Cfv::from_spheres(vec![Sphere {
        center: rpar_core::scenario::end_effector_centre(&robot, &a),
        radius: 2.0,
        stroke: 0,
    }]);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let fine = refine(&v, &[a, b, c], 1.0, 400);
    assert_eq!(
        fine,
        vec![a, c],
        "the half-degree stop is gone, the ends exact"
    );
    let timed = time_parameterise(&robot, &fine, 0.01, 1.0);
    assert!(
        timed.waypoint_times.windows(2).all(|w| w[1] > w[0]),
        "{:?}",
        timed.waypoint_times
    );
    assert!(
        path_duration(&robot, &fine, 1.0) < path_duration(&robot, &[a, b, c], 1.0),
        "the stop cost time"
    );
}

/// The CFV's guide measures the way through the painted volume, not the straight line: along a
/// U of spheres (up 0.3 m, across 0.4 m, down 0.3 m) from one foot to the other it is the U's
/// length less what the two corners cut (at most two radii each), where the straight line is
/// 0.4 m; a sphere painted apart has no way, nor has a point outside every sphere.
#[test]
fn the_guide_follows_the_painted_way_round_a_bend() {
    use rpar_core::plan::Guide;
    let (r, step) = (0.05, 0.02);
    let corners: [Vector3<f64>; 4] = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 0.3),
        Vector3::new(0.4, 0.0, 0.3),
        Vector3::new(0.4, 0.0, 0.0),
    ];
    let mut spheres = Vec::new();
    for w in corners.windows(2) {
        let n = ((w[1] - w[0]).norm() / step).round() as usize;
        for i in 0..n {
            spheres.push(Sphere {
                center: w[0] + (w[1] - w[0]) * (i as f64 / n as f64),
                radius: r,
                stroke: 0,
            });
        }
    }
    spheres.push(Sphere {
        center: corners[3],
        radius: r,
        stroke: 0,
    });
    let apart = Vector3::new(2.0, 0.0, 0.0);
    spheres.push(Sphere {
        center: apart,
        radius: r,
        stroke: 0,
    });
    let cfv = Cfv::from_spheres(spheres);
    let guide = Guide::new(&cfv, &corners[3], 1.0);
    let u = 1.0;
    let from_foot = guide.distance(&cfv, &corners[0]);
    assert!(
        (u - 4.0 * r..=u + 1e-9).contains(&from_foot),
        "{from_foot} m round the U (its length {u} m, the straight line 0.4 m)"
    );
    let at_goal = guide.distance(&cfv, &corners[3]);
    assert!(at_goal < 1e-9, "{at_goal}");
    let top = guide.distance(&cfv, &corners[1]);
    assert!(
        (0.7 - 2.0 * r..=0.7 + 1e-9).contains(&top),
        "{top} m from the first corner (0.7 m along the U)"
    );
    assert!(guide.distance(&cfv, &apart).is_infinite());
    assert!(
        guide
            .distance(&cfv, &Vector3::new(0.2, 0.0, 0.0))
            .is_infinite()
    );
}

/// The lower bound on a leg's duration: equal to the timed path's duration for a move of one
/// joint (its own trapezoid, computed there by the synchronised profile), and under the timed
/// duration of every path tried between the same ends: the straight move and 2,000 random paths
/// of one to four waypoints, at full and half speed. Some of them come within 5 % of it, so
/// it is not loose either.
#[test]
fn no_path_between_two_configurations_is_faster_than_their_lower_bound() {
    let robot = RobotModel::load("kr6r900").expect("kr6");
    let mut rng = rpar_core::rng::SplitMix64::new(46);
    let random = |rng: &mut rpar_core::rng::SplitMix64| {
        let (lo, hi) = robot.limits();
        Joints::from_fn(6, |j| rng.range(lo[j].max(-2.0), hi[j].min(2.0)))
    };
    for speed in [1.0, 0.5] {
        for j in 0..6 {
            for d in [0.01, 0.3, 2.5] {
                let a = Joints::zeros(6);
                let mut b = a;
                b[j] = d;
                let t = path_duration(&robot, &[a, b], speed);
                let lb = min_duration(&robot, &a, &b, speed);
                assert!(
                    (t - lb).abs() < 1e-12 * t.max(1.0),
                    "joint {j} by {d}: {t} vs {lb}"
                );
            }
        }
        let mut close = 0;
        for _ in 0..2_000 {
            let (a, b) = (random(&mut rng), random(&mut rng));
            let lb = min_duration(&robot, &a, &b, speed);
            let straight = path_duration(&robot, &[a, b], speed);
            assert!(straight >= lb - 1e-12, "straight {straight} < {lb}");
            let n = 1 + rng.index(4);
            let mut path = vec![a];
            for k in 1..=n {
                // Near the straight line or anywhere, so both tight and loose paths are tried.
                let on = a + (b - a) * (k as f64 / (n + 1) as f64);
                let off = random(&mut rng);
                let w = if rng.unit() < 0.5 { 0.0 } else { rng.unit() };
                path.push(on + (off - on) * w);
            }
            path.push(b);
            let t = path_duration(&robot, &path, speed);
            assert!(t >= lb - 1e-12, "{t} < {lb} along {path:?}");
            close += usize::from(straight <= 1.05 * lb);
        }
        assert!(close > 0, "no straight move within 5 % of its bound");
    }
}

#[test]
fn time_parameterisation_respects_every_limit() {
    let robot = RobotModel::load("kr6r900").expect("kr6");
    let path = vec![
        Joints::zeros(6),
        Joints::from([0.5, -0.3, 0.4, 1.0, 0.2, -2.0]),
        Joints::from([0.52, -0.3, 0.4, 1.0, 0.2, -2.0]),
        Joints::from([-1.0, 0.4, -0.6, 0.0, 0.8, 1.0]),
    ];
    let dt = 0.001;
    let timed = time_parameterise(&robot, &path, dt, 1.0);
    assert!((path_duration(&robot, &path, 1.0) - timed.duration).abs() < 1e-12);
    let (vmax, amax) = (robot.vmax(), robot.amax());
    assert_eq!(timed.q.first(), path.first());
    assert_eq!(timed.q.last(), path.last());
    for i in 1..timed.t.len() {
        let h = timed.t[i] - timed.t[i - 1];
        assert!(h > 0.0 && h <= dt + 1e-12);
        let v = (timed.q[i] - timed.q[i - 1]) / h;
        for j in 0..6 {
            assert!(
                v[j].abs() <= vmax[j] * (1.0 + 1e-9),
                "joint {j} speed {} > {}",
                v[j],
                vmax[j]
            );
        }
        if i + 1 < timed.t.len() {
            let h2 = timed.t[i + 1] - timed.t[i];
            let v2 = (timed.q[i + 1] - timed.q[i]) / h2;
            let acc = (v2 - v) / (0.5 * (h + h2));
            for j in 0..6 {
                assert!(
                    acc[j].abs() <= amax[j] * (1.0 + 1e-6),
                    "joint {j} acceleration {} > {}",
                    acc[j],
                    amax[j]
                );
            }
        }
    }
    // The profile is not needlessly slow: on each straight joint move the path speed ṡ is
    // bounded by min_j vmax_j/|Δq_j| and s̈ by min_j amax_j/|Δq_j|, so the fastest rest-to-rest
    // move takes 2√(1/a) (triangle) or v/a + 1/v (trapezoid); the move must take that long, and
    // the joint that binds the speed must reach its limit whenever the trapezoid has a cruise.
    for (k, w) in path.windows(2).enumerate() {
        let d = w[1] - w[0];
        let (mut v, mut a, mut binding) = (f64::INFINITY, f64::INFINITY, 0);
        for j in 0..6 {
            if d[j].abs() > 0.0 {
                if vmax[j] / d[j].abs() < v {
                    v = vmax[j] / d[j].abs();
                    binding = j;
                }
                a = a.min(amax[j] / d[j].abs());
            }
        }
        let fastest = if v * v / a >= 1.0 {
            2.0 * (1.0 / a).sqrt()
        } else {
            v / a + 1.0 / v
        };
        let (t0, t1) = (timed.waypoint_times[k], timed.waypoint_times[k + 1]);
        assert!(
            ((t1 - t0) - fastest).abs() < 1e-9,
            "move {k}: {} s, the fastest is {fastest} s",
            t1 - t0
        );
        if v * v / a < 1.0 {
            let peak = (1..timed.t.len())
                .filter(|&i| timed.t[i] > t0 && timed.t[i] <= t1)
                .map(|i| {
                    ((timed.q[i][binding] - timed.q[i - 1][binding])
                        / (timed.t[i] - timed.t[i - 1]))
                        .abs()
                })
                .fold(0.0, f64::max);
            assert!(
                peak > 0.999 * vmax[binding],
                "move {k}: joint {binding} peaks at {peak}, its limit is {}",
                vmax[binding]
            );
        }
    }
    // Waypoints are passed exactly, at rest.
    for (w, &t) in path.iter().zip(&timed.waypoint_times) {
        let i = timed
            .t
            .iter()
            .position(|&x| (x - t).abs() < 1e-12)
            .expect("waypoint sample");
        assert!((timed.q[i] - w).norm() < 1e-12);
    }
    let slow = time_parameterise(&robot, &path, dt, 0.5);
    assert!(slow.duration > 1.9 * timed.duration);
}

#[test]
fn coarse_to_fine_keeps_to_the_fine_lattice_and_falls_back_to_the_plain_search() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let plain = BeamSearch {
        coarse: 1,
        ..BeamSearch::default()
    };
    let eps = plain.eps[0];
    let coarse = BeamSearch {
        coarse: 4,
        ..BeamSearch::default()
    };
    let one = coarse
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("path");
    let two = coarse
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("path");
    assert_eq!(one.waypoints, two.waypoints, "deterministic");
    assert_eq!(one.waypoints[0], a);
    assert_eq!(*one.waypoints.last().expect("goal"), b);
    // Every waypoint but the goal is a point of the fine lattice a + ε·ℤⁿ.
    for q in &one.waypoints[..one.waypoints.len() - 1] {
        for j in 0..6 {
            let k = (q[j] - a[j]) / eps;
            assert!(
                (k - k.round()).abs() < 1e-9,
                "joint {j} off the lattice: {k}"
            );
        }
    }
    assert_path_inside(&robot, &cfv, &one.waypoints);
    // Steps 16 ε long leave the tube at once: the coarse search is exhausted and the plain
    // search's path comes out unchanged.
    let too_coarse = BeamSearch {
        coarse: 16,
        ..BeamSearch::default()
    };
    let fallback = too_coarse
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("path");
    let reference = plain
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("path");
    assert_eq!(fallback.waypoints, reference.waypoints);
    assert!(fallback.stats.iterations > reference.stats.iterations);
}

/// The coarse path kept (`fine: false`, rpar's full default) is the refined path's skeleton:
/// every waypoint but the goal on the coarse lattice a + C·ε·ℤⁿ, each one in the refined path in
/// order (a fine piece runs from one coarse waypoint to the next), every segment inside by the
/// dense oracle, in fewer iterations.
#[test]
fn the_coarse_path_kept_is_the_refined_paths_skeleton() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let refined = BeamSearch {
        coarse: 4,
        ..BeamSearch::default()
    };
    let kept = BeamSearch {
        fine: false,
        ..refined.clone()
    };
    let eps = refined.eps[0];
    let r = refined
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("refined");
    let c = kept
        .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
        .expect("kept");
    assert_eq!(
        (r.stats.search, c.stats.search),
        ("coarse_to_fine", "coarse")
    );
    assert_eq!((c.waypoints[0], *c.waypoints.last().expect("goal")), (a, b));
    for q in &c.waypoints[..c.waypoints.len() - 1] {
        for j in 0..6 {
            let k = (q[j] - a[j]) / (4.0 * eps);
            assert!(
                (k - k.round()).abs() < 1e-9,
                "joint {j} off the coarse lattice: {k}"
            );
        }
    }
    let mut at = 0;
    for q in &c.waypoints {
        at += r.waypoints[at..]
            .iter()
            .position(|p| p == q)
            .unwrap_or_else(|| panic!("coarse waypoint {q:?} not in the refined path after {at}"));
    }
    assert!(c.waypoints.len() < r.waypoints.len());
    assert!(
        c.stats.iterations < r.stats.iterations,
        "{} against {}",
        c.stats.iterations,
        r.stats.iterations
    );
    assert_path_inside(&robot, &cfv, &c.waypoints);
}

/// Searches that run at once share the cores (a helper thread is benched while others run):
/// each finds the path it finds alone, whatever the overlap.
#[test]
fn beam_searches_side_by_side_find_the_paths_they_find_alone() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let run = |k: usize, threads: usize| {
        let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
        let beam = BeamSearch {
            k,
            threads,
            ..BeamSearch::default()
        };
        let out = beam
            .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
            .expect("path");
        (out.waypoints, out.stats.iterations, out.stats.expanded)
    };
    let alone: Vec<_> = [(8, 2), (3, 2), (8, 0)]
        .iter()
        .map(|&(k, t)| run(k, t))
        .collect();
    let together: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = [(8, 2), (3, 2), (8, 0)]
            .iter()
            .map(|&(k, t)| scope.spawn(move || run(k, t)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("search thread"))
            .collect()
    });
    for (i, (t, a)) in together.iter().zip(&alone).enumerate() {
        assert_eq!(t, a, "search {i}: side by side and alone");
    }
}

#[test]
fn the_beam_finds_the_same_path_on_any_number_of_threads() {
    // The plain search and coarse to fine, on one to four threads (more threads than cores
    // included): the same waypoints, iterations and expansions. (The number of checks differs:
    // threads check a few candidates past the k-th valid one, and may check one configuration at
    // once.) Each run has a fresh validator, so that no run inherits another's remembered
    // checks.
    let (robot, a, b, cfv) = reference_task().expect("task");
    for (coarse, k) in [(1, 8), (1, 3), (4, 8), (0, 8)] {
        let run = |threads: usize| {
            let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
            let beam = BeamSearch {
                k,
                coarse,
                threads,
                ..BeamSearch::default()
            };
            let out = beam
                .plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
                .expect("path");
            (out.waypoints, out.stats)
        };
        let (one, s1) = run(1);
        assert_path_inside(&robot, &cfv, &one);
        for threads in [2, 3, 4] {
            let (path, s) = run(threads);
            assert_eq!(path, one, "coarse {coarse}, k {k}: {threads} threads");
            assert_eq!(
                (s.iterations, s.expanded),
                (s1.iterations, s1.expanded),
                "coarse {coarse}, k {k}: {threads} threads"
            );
        }
    }
}

/// Where the paper's search dies in a pocket of the tube (a narrow beam on the reference task),
/// the search goes on from the frontier and finds a path, checked densely with the CFV module;
/// where the paper's search runs through, it is the same search, node for node.
#[test]
fn the_beam_goes_on_from_the_frontier_where_the_papers_search_dies() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let plan = |k: usize, eps: f64, backtrack: bool| {
        let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
        let beam = BeamSearch {
            k,
            eps: Joints::repeat(6, eps),
            coarse: 1,
            threads: 1,
            backtrack,
            ..BeamSearch::default()
        };
        beam.plan(&problem(&v, a, b, &GravityEffort), &JobControl::none())
    };
    for (k, eps) in [(1, 0.05), (2, 0.1), (3, 0.08)] {
        match plan(k, eps, false) {
            Err(
                e @ PlanError::BeamExhausted {
                    searched_all: false,
                    ..
                },
            ) => assert!(e.to_string().contains("go on from the frontier"), "{e}"),
            other => panic!("k {k}, ε {eps}: the paper's search was expected to die: {other:?}"),
        }
        let out = plan(k, eps, true).expect("a path past the pocket");
        assert!(out.stats.refills > 0, "k {k}, ε {eps}: refilled");
        let p = &out.waypoints;
        assert_eq!((p.first(), p.last()), (Some(&a), Some(&b)));
        assert_path_inside(&robot, &cfv, p);
        // Every step but the last (to the exact goal) is one ε along one joint.
        for w in p[..p.len() - 1].windows(2) {
            let d = w[1] - w[0];
            let moved: Vec<f64> = d.iter().copied().filter(|x| x.abs() > 1e-12).collect();
            assert!(
                moved.len() == 1 && (moved[0].abs() - eps).abs() < 1e-9,
                "k {k}, ε {eps}: a step {d:?}"
            );
        }
    }
    for (k, eps) in [(3, 0.05), (8, 0.05)] {
        let paper = plan(k, eps, false).expect("the paper's search runs through");
        let on = plan(k, eps, true).expect("and with backtracking");
        assert_eq!(on.waypoints, paper.waypoints, "k {k}, ε {eps}");
        assert_eq!(on.stats.iterations, paper.stats.iterations);
        assert_eq!(on.stats.validity_checks, paper.stats.validity_checks);
        assert_eq!((on.stats.refills, paper.stats.refills), (0, 0));
    }
}

/// With no lattice path to the goal, the frontier runs dry, and by then the search has kept
/// every point a flood fill of the lattice reaches: the closest approach it reports is the
/// flood fill's, and it kept at least as many nodes.
#[test]
fn with_no_path_the_frontier_runs_dry_after_every_reachable_point() {
    let (robot, a, b, _) = reference_task().expect("task");
    // At each end one sphere a little larger than the end-effector's bounding ball: only a
    // pocket of configurations around each keeps the cylinder inside, and the two are apart.
    let ee = &robot.end_effector;
    let ball = (ee.radius.powi(2) + (ee.length / 2.0).powi(2)).sqrt();
    let around = |q: &Joints| Sphere {
        center: (robot.end_effector_pose(q) * nalgebra::Point3::new(0.0, 0.0, ee.length / 2.0))
            .coords,
        radius: ball + 0.03,
        stroke: 0,
    };
    let cfv = Cfv::from_spheres(vec![around(&a), around(&b)]);
    let eps = 0.1;
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    assert!(v.check(&a).is_ok());
    // The flood fill over the same lattice and the same checks.
    let step = |q: &Joints, j: usize, s: f64| {
        let mut n = *q;
        n[j] += s * eps;
        n
    };
    let key = |q: &Joints| -> Vec<i64> {
        q.iter()
            .zip(a.iter())
            .map(|(x, s)| ((x - s) / eps).round() as i64)
            .collect()
    };
    let mut seen = std::collections::HashSet::from([key(&a)]);
    let mut queue = std::collections::VecDeque::from([a]);
    let mut best = (a - b).norm();
    while let Some(q) = queue.pop_front() {
        best = best.min((q - b).norm());
        for j in 0..6 {
            for s in [1.0, -1.0] {
                let n = step(&q, j, s);
                if robot.within_limits(&n, 0.0)
                    && !seen.contains(&key(&n))
                    && v.check_segment(&q, &n).is_ok()
                {
                    seen.insert(key(&n));
                    queue.push_back(n);
                }
            }
        }
    }
    assert!(seen.len() > 20, "a pocket of {} points", seen.len());
    let beam = BeamSearch {
        k: 4,
        eps: Joints::repeat(6, eps),
        coarse: 1,
        threads: 1,
        ..BeamSearch::default()
    };
    let limits = PlanLimits {
        max_iterations: 1_000_000,
        max_time: std::time::Duration::from_secs(60),
    };
    let problem = PlanProblem {
        validator: &v,
        start: a,
        goal: b,
        limits,
        cost: &JointDistance,
    };
    match beam.plan(&problem, &JobControl::none()) {
        Err(PlanError::BeamExhausted {
            closest,
            stats,
            searched_all,
        }) => {
            assert!(searched_all, "the frontier ran dry");
            assert!(
                (closest.distance - best).abs() < 1e-9,
                "closest {} vs the flood fill's {best}",
                closest.distance
            );
            assert!(stats.refills > 0);
            assert!(
                stats.expanded >= seen.len(),
                "kept {} of {} reachable points",
                stats.expanded,
                seen.len()
            );
        }
        other => panic!("expected the frontier to run dry, got {other:?}"),
    }
}

/// A leg that runs out of iterations says how many it ran, whichever stage spent them: with a
/// limit too small for the reference task, the coarse-to-fine search (alone, and from both
/// ends) reports exactly the limit's iterations, and the closest approach it reports is nearer
/// the goal than the start is.
#[test]
fn a_leg_out_of_iterations_reports_the_iterations_it_ran() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    for limit in [3, 30] {
        let p = PlanProblem {
            limits: PlanLimits {
                max_iterations: limit,
                ..PlanLimits::default()
            },
            ..problem(&v, a, b, &GravityEffort)
        };
        let beam = BeamSearch::default();
        let e = beam
            .plan(&p, &JobControl::none())
            .expect_err("too few iterations");
        assert!(matches!(e, PlanError::IterationLimit { .. }), "{e}");
        let stats = e.stats().expect("stats");
        assert_eq!(stats.iterations, limit, "{stats:?}");
        assert!(stats.validity_checks > 0, "{stats:?}");
        let PlanError::IterationLimit { closest, .. } = &e else {
            unreachable!("matched above")
        };
        assert!(
            closest.distance < rpar_core::plan::dist_to_goal(&a, &b),
            "{closest:?}"
        );
    }
}
