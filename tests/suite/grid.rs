//! Every arm on every case study (#46 item 6): the five built-in and URDF arms put into Figs. 14
//! and 15 and the UR5e scene (the Panda's scene has no task), each as painted and painted again
//! by two other users (as in
//! `perturbed.rs`), through the comparison's own runner. Wherever an arm reaches a task's
//! configurations, the default search plans the task, or RRT-Connect fails on it too. The
//! criterion is the outcome, not the time: planning time is only reported
//! (`RPAR_GRID_REPORT=FILE` writes each leg's `planning_ms` and iterations, for BENCHMARKS.md's
//! table).

use std::path::Path;

use rpar_core::job::JobControl;
use rpar_core::plan::{OTHER_SEARCH_MIN_ITERATIONS, PlannerChoice, TaskSettings, plan_task};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_scene::{Scene, SceneFile};
use serde_json::Value;

use crate::common::tmp;
use crate::perturbed::repainted;

const ROBOTS: [&str; 5] = ["puma560", "irb120", "kr6r900", "ur5e", "panda"];

/// The most iterations any leg of the grid may take.
const MAX_ITERATIONS: u64 = 1_000;

#[test]
fn every_arm_plans_every_case_study_wherever_rrt_connect_does() {
    let mut report = vec!["scene,painting,robot,task,leg,planning_ms,iterations".to_string()];
    let (mut planned, mut unreachable) = (0, 0);
    let mut slowest: (u64, String) = (0, String::new());
    let mut gates = Gates::default();
    for path in [
        "scenes/pick_place_full.ron",
        "scenes/pick_place_miniature.ron",
        "scenes/pick_place_ur5e.ron",
    ] {
        let p = Path::new(path);
        let text = std::fs::read_to_string(p).expect("scene");
        let file: SceneFile = rpar_core::io::from_ron(&text, p, "a scene").expect("scene file");
        for painting in [None, Some(3000), Some(3001)] {
            let painted = painting.map_or_else(|| file.clone(), |s| repainted(&file, s));
            let scene = Scene::from_str(&ron::to_string(&painted).expect("ron"), p)
                .unwrap_or_else(|e| panic!("{path} painting {painting:?}: {e}"));
            let out = tmp(
                "grid",
                &format!(
                    "{}_{}",
                    p.file_stem().and_then(|s| s.to_str()).unwrap_or("scene"),
                    painting.unwrap_or(0)
                ),
            );
            let spec = rpar_run::compare::CompareSpec {
                robots: ROBOTS.iter().map(|s| (*s).to_string()).collect(),
                tip: None,
                mount: None,
                out,
            };
            let compared = rpar_run::compare::compare(
                path,
                &scene,
                &spec,
                &rpar_run::Tally::default(),
                &JobControl::none(),
            )
            .unwrap_or_else(|e| panic!("{path}: {e}"));
            for row in &compared.robots {
                let name = format!("{path} painting {painting:?} {}", row.robot);
                if !row.configurations_reachable.iter().all(|r| *r) {
                    unreachable += 1;
                    continue;
                }
                let folder = row
                    .folder
                    .as_ref()
                    .unwrap_or_else(|| panic!("{name}: no folder"));
                let run: Value = serde_json::from_str(
                    &std::fs::read_to_string(folder.join("report.json")).expect("report"),
                )
                .expect("json");
                let tasks = run["tasks"].as_array().expect("tasks");
                for (k, t) in tasks.iter().enumerate() {
                    let task = t["name"].as_str().unwrap_or("?");
                    match t["legs"].as_array() {
                        Some(legs) => {
                            planned += 1;
                            for (l, leg) in legs.iter().enumerate() {
                                let it =
                                    waited_for(&format!("{name} {task} leg {l}"), leg, &mut gates);
                                if it > slowest.0 {
                                    slowest = (it, format!("{name} {task} leg {l}"));
                                }
                                report.push(format!(
                                    "{path},{},{},{task},{l},{:.1},{}",
                                    painting.unwrap_or(0),
                                    row.robot,
                                    leg["planning_ms"].as_f64().unwrap_or(f64::NAN),
                                    leg["iterations"]
                                ));
                            }
                        }
                        // Not planned: RRT-Connect, on the candidate's own scene, must fail
                        // too.
                        None => {
                            let own = Scene::load(&folder.join("scene.ron")).expect("candidate");
                            let (spec, qs) = &own.tasks[k];
                            let v =
                                Validator::new(&own.robot, &own.cfv, &[], CheckSettings::default());
                            let rrt = TaskSettings {
                                planner: PlannerChoice::RrtConnect,
                                ..spec.settings.clone()
                            };
                            let by_rrt = plan_task(&own.robot, &v, qs, &rrt, &JobControl::none());
                            assert!(
                                by_rrt.is_err(),
                                "{name}: the default search found no path for {task} ({}), RRT-Connect did",
                                t["message"]
                            );
                        }
                    }
                }
            }
        }
    }
    assert!(
        planned >= 12,
        "{planned} tasks planned, {unreachable} arms unreachable"
    );
    // Each way the other searches go is met at least once: the unguided route kept, the one
    // factor lower kept, and a failed unguided search not followed by another.
    assert!(
        gates.unguided_kept > 0 && gates.lower_kept > 0 && gates.stopped > 0,
        "{gates:?}"
    );
    // The worst case, counted in iterations of every search a leg waited for (the same on any
    // machine): before the CFV's guide the KR 6's Fig. 15 conveyor leg took 10,486; guided,
    // with the other searches, none takes more than 500.
    assert!(
        slowest.0 <= MAX_ITERATIONS,
        "{} took {} iterations",
        slowest.1,
        slowest.0
    );
    if let Ok(out) = std::env::var("RPAR_GRID_REPORT") {
        std::fs::write(out, report.join("\n") + "\n").expect("report");
    }
}

/// How the other searches of the legs went (`PlanStats::tried`).
#[derive(Debug, Default)]
struct Gates {
    /// Legs that kept the unguided search at the first's factor.
    unguided_kept: usize,
    /// Legs that kept the search one factor lower.
    lower_kept: usize,
    /// Legs whose unguided search at the first's factor failed, and so tried nothing more.
    stopped: usize,
}

/// The iterations of every search `leg` (a report's leg) waited for, after checking its list of
/// searches: the first the guided one at the picked factor, then the same factor unguided and,
/// only when that found a path, one factor lower; each other search within its budget; one kept,
/// whose search is the leg's.
fn waited_for(name: &str, leg: &Value, gates: &mut Gates) -> u64 {
    let iterations = |t: &Value| t["iterations"].as_u64().unwrap_or(u64::MAX);
    let Some(tried) = leg["tried"].as_array().filter(|t| !t.is_empty()) else {
        return iterations(leg);
    };
    let kinds: Vec<(u64, bool)> = tried
        .iter()
        .map(|t| (t["coarse"].as_u64().unwrap_or(0), t["guided"] == true))
        .collect();
    let found: Vec<bool> = tried.iter().map(|t| !t["path"].is_null()).collect();
    let f = kinds[0].0;
    match kinds.as_slice() {
        [(_, true), (c, false)] if *c == f => {
            assert!(!found[1], "{name}: {leg}");
            gates.stopped += 1;
        }
        [(_, true), (c, false), (l, false)] if *c == f && *l + 1 == f => {
            assert!(
                found[1],
                "{name}: a search after a failed unguided one: {leg}"
            );
        }
        _ => panic!("{name}: searches {kinds:?}"),
    }
    let budget = iterations(&tried[0]).max(OTHER_SEARCH_MIN_ITERATIONS as u64);
    for t in &tried[1..] {
        assert!(iterations(t) <= budget, "{name}: over its budget: {leg}");
    }
    let kept: Vec<usize> = (0..tried.len())
        .filter(|&i| tried[i]["kept"] == true)
        .collect();
    assert_eq!(kept.len(), 1, "{name}: {leg}");
    let k = kept[0];
    assert!(found[k], "{name}: {leg}");
    assert_eq!(
        (leg["coarse"].as_u64().unwrap_or(0), leg["guided"] == true),
        kinds[k],
        "{name}: {leg}"
    );
    assert_eq!(leg["iterations"], tried[k]["iterations"], "{name}: {leg}");
    match k {
        1 => gates.unguided_kept += 1,
        2 => gates.lower_kept += 1,
        _ => {}
    }
    tried.iter().map(iterations).sum()
}

/// The KR 6's Fig. 15 table leg unguided, where the beam circles a pocket near the goal for
/// thousands of iterations, is planned from the goal back: the path is the same on one thread
/// and on two, and every timed sample of it is inside the CFV by the validator's own check.
/// (Guided, the forward search plans it in 50.)
#[test]
fn a_leg_planned_from_the_goal_is_valid_and_the_same_on_any_thread_count() {
    let path = Path::new("scenes/pick_place_miniature.ron");
    let scene = Scene::load(path).expect("scene");
    let spec = rpar_run::compare::CompareSpec {
        robots: vec!["kr6r900".into()],
        tip: None,
        mount: None,
        out: tmp("grid", "kr6_from_goal"),
    };
    let compared = rpar_run::compare::compare(
        "fig15",
        &scene,
        &spec,
        &rpar_run::Tally::default(),
        &JobControl::none(),
    )
    .expect("compare");
    let folder = compared.robots[0].folder.clone().expect("a run folder");
    let own = Scene::load(&folder.join("scene.ron")).expect("the candidate's scene");
    let (task, qs) = own
        .tasks
        .iter()
        .find(|(t, _)| t.name == "to_table")
        .expect("the table task");
    let mut paths = Vec::new();
    for threads in [1, 2] {
        let mut settings = task.settings.clone();
        if let PlannerChoice::Beam {
            threads: t, guide, ..
        } = &mut settings.planner
        {
            *t = threads;
            *guide = Some(0.0);
        }
        let v = Validator::new(&own.robot, &own.cfv, &[], CheckSettings::default());
        let plan = plan_task(&own.robot, &v, qs, &settings, &JobControl::none())
            .unwrap_or_else(|(leg, e)| panic!("leg {leg}: {e}"));
        assert!(plan.legs[0].stats.from_goal, "{:?}", plan.legs[0].stats);
        for q in &plan.timed.q {
            assert!(v.check(q).is_ok(), "a sample leaves the CFV");
        }
        assert_eq!(plan.waypoints.first(), qs.first());
        assert_eq!(plan.waypoints.last(), qs.last());
        paths.push(plan.waypoints);
    }
    assert_eq!(paths[0], paths[1], "one thread and two plan the same path");
}
