//! Every scene in `scenes/` runs headlessly through `rpar run` with its expectations holding,
//! and its outputs check against independent truth: each timed path sample is re-checked inside
//! the scene's CFV, paths start and end at the task's configurations, and the robot programs (in
//! the formats each robot gets) and the PLY are well formed. A failing expectation exits 3; the
//! scene parser never panics on mutated input.

use crate::common;

use std::path::{Path, PathBuf};

use rpar_core::Joints;
use rpar_core::io::read_csv;
use rpar_core::program::Format;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_scene::Scene;

fn scenes() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir("scenes")
        .expect("scenes/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_scene_runs_with_its_expectations() {
    let all = scenes();
    assert!(all.len() >= 3, "{all:?}");
    for path in all {
        let scene = Scene::load(&path).expect("loads");
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .expect("name")
            .to_string();
        let out = common::tmp("scenes_run", &stem);
        let (code, _, stderr) = common::run(&[
            "run",
            path.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert_eq!(code, 0, "{}: {stderr}", path.display());
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("report.json")).expect("report"),
        )
        .expect("json");
        assert_eq!(report["all_expectations_hold"], true);
        let v = Validator::new(&scene.robot, &scene.cfv, &[], CheckSettings::default());
        for (spec, qs) in &scene.tasks {
            let rows: Vec<Vec<f64>> = read_csv(
                &out.join(format!("path_{}.csv", spec.name)),
                &["t", "q1", "q2", "q3", "q4", "q5", "q6"],
            )
            .expect("path csv")
            .into_iter()
            .map(|(_, r)| r)
            .collect();
            let q: Vec<Joints> = rows.iter().map(|r| Joints::from_slice(&r[1..])).collect();
            assert!(
                (q[0] - qs[0]).norm() < 1e-9,
                "{}: starts at the start",
                spec.name
            );
            assert!(
                (q[q.len() - 1] - qs[qs.len() - 1]).norm() < 1e-9,
                "{}: ends at the goal",
                spec.name
            );
            for (i, qi) in q.iter().enumerate() {
                assert!(
                    v.check(qi).is_ok(),
                    "{}: sample {i} leaves the CFV",
                    spec.name
                );
            }
            for w in rows.windows(2) {
                assert!(w[1][0] > w[0][0], "time increases");
            }
            // Each program the robot gets is there and well formed at a glance (the formats'
            // readers are in rpar_core's program tests).
            for format in Format::for_robot(&scene.robot) {
                if format == Format::Csv {
                    continue;
                }
                let file = out.join(format!("{}{}", spec.name, format.suffixes()[0]));
                let text = std::fs::read_to_string(&file)
                    .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
                let (head, tail) = match format {
                    Format::Rapid => ("MODULE ", "ENDMODULE"),
                    Format::Krl => ("&ACCESS", "END"),
                    Format::UrScript => ("def ", "end"),
                    Format::Fanuc => ("/PROG", "/END"),
                    Format::Ros2 | Format::MoveIt => ("# ", "}"),
                    _ => ("{", "}"),
                };
                assert!(
                    text.starts_with(head) && text.trim_end().ends_with(tail),
                    "{}",
                    file.display()
                );
            }
            let png = std::fs::read(out.join(format!("joints_{}.png", spec.name))).expect("plot");
            assert_eq!(&png[1..4], b"PNG");
        }
        for (spec, _, truth) in &scene.curves {
            let curve: Vec<Vec<f64>> = read_csv(
                &out.join(format!("curve_{}.csv", spec.name)),
                &["t", "x", "y", "z", "sx", "sy", "sz"],
            )
            .expect("curve csv")
            .into_iter()
            .map(|(_, r)| r)
            .collect();
            assert!(
                curve.len() > 50 && curve.iter().all(|r| r[4] > 0.0 && r[5] > 0.0 && r[6] > 0.0)
            );
            if let Some(t) = truth {
                let worst = curve
                    .iter()
                    .map(|r| t.distance(&nalgebra::Vector3::new(r[1], r[2], r[3])))
                    .fold(0.0, f64::max);
                assert!(
                    worst < 0.01,
                    "{}: learned curve {worst} m off the seam",
                    spec.name
                );
            }
            if spec.follow.is_none() {
                continue;
            }
            let rows: Vec<Vec<f64>> = read_csv(
                &out.join(format!("path_{}.csv", spec.name)),
                &["t", "q1", "q2", "q3", "q4", "q5", "q6"],
            )
            .expect("follow csv")
            .into_iter()
            .map(|(_, r)| r)
            .collect();
            let ee = &scene.robot.end_effector;
            let pts: Vec<nalgebra::Vector3<f64>> = curve
                .iter()
                .map(|r| nalgebra::Vector3::new(r[1], r[2], r[3]))
                .collect();
            for (i, r) in rows.iter().enumerate() {
                let q = Joints::from_slice(&r[1..]);
                assert!(
                    v.check(&q).is_ok(),
                    "{}: follow sample {i} leaves the CFV",
                    spec.name
                );
                // The end-effector's far end is on the learned curve.
                let tip =
                    scene.robot.end_effector_pose(&q) * nalgebra::Point3::new(0.0, 0.0, ee.length);
                let d = pts
                    .windows(2)
                    .map(|w| {
                        let (a, b) = (w[0], w[1]);
                        let u = ((tip.coords - a).dot(&(b - a)) / (b - a).norm_squared())
                            .clamp(0.0, 1.0);
                        (tip.coords - (a + (b - a) * u)).norm()
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    d < 1e-3,
                    "{}: sample {i} tip {d} m off the curve",
                    spec.name
                );
            }
        }
        if !scene.cfv.is_empty() {
            let ply = std::fs::read_to_string(out.join("cfv.ply")).expect("ply");
            let header: Vec<&str> = ply.lines().take_while(|l| *l != "end_header").collect();
            let count = |k: &str| {
                header
                    .iter()
                    .find_map(|l| l.strip_prefix(k))
                    .and_then(|n| n.trim().parse::<usize>().ok())
                    .expect("element count")
            };
            let (nv, nf) = (count("element vertex"), count("element face"));
            assert_eq!(nv, scene.cfv.len() * 42);
            assert_eq!(ply.lines().count(), header.len() + 1 + nv + nf);
        }
    }
}

#[test]
fn a_failing_expectation_exits_3_with_its_report() {
    let text = std::fs::read_to_string("scenes/pick_place_full.ron").expect("scene");
    let text = text.replace(
        "MaxDuration(\"transfer\", 20.0)",
        "MaxDuration(\"transfer\", 0.01)",
    );
    let dir = common::tmp("scenes_run", "failing");
    std::fs::create_dir_all(&dir).expect("dir");
    let scene = dir.join("scene.ron");
    let text = text.replace(
        "../assets/",
        &format!(
            "{}/assets/",
            std::env::current_dir().expect("cwd").display()
        ),
    );
    std::fs::write(&scene, text).expect("write");
    let out = dir.join("out");
    let (code, _, stderr) = common::run(&[
        "run",
        scene.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 3, "{stderr}");
    assert!(stderr.contains("MaxDuration"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    assert_eq!(report["all_expectations_hold"], false);
}

/// `search: paper` is the paper's §3.3 search; on Fig. 14 its beam never dies, so it is the
/// search every scene ran before coarse to fine became the default (`coarse: 1`, going on from
/// the frontier), node for node: the same waypoints, iterations and expansions, no refill. The
/// default plans the same leg coarse to fine and says so.
#[test]
fn the_papers_search_on_fig_14_is_the_former_default_node_for_node() {
    use rpar_core::job::JobControl;
    use rpar_core::plan::{TaskSettings, plan_task};
    let scene = Scene::load(Path::new("scenes/pick_place_full.ron")).expect("Fig. 14");
    let (_, qs) = &scene.tasks[0];
    let plan = |settings: &str| {
        let settings: TaskSettings = ron::from_str(settings).expect("settings");
        let v = Validator::new(&scene.robot, &scene.cfv, &[], CheckSettings::default());
        plan_task(&scene.robot, &v, qs, &settings, &JobControl::none()).expect("a path")
    };
    let paper = plan("(planner: beam(k: 8, eps_deg: [3.0], search: paper))");
    let former = plan("(planner: beam(k: 8, eps_deg: [3.0], coarse: 1))");
    let default = plan("(planner: beam(k: 8, eps_deg: [3.0]))");
    let (p, f) = (&paper.legs[0], &former.legs[0]);
    assert_eq!(p.waypoints, f.waypoints, "node for node");
    assert_eq!(p.stats.iterations, f.stats.iterations);
    assert_eq!(p.stats.expanded, f.stats.expanded);
    assert_eq!((p.stats.refills, f.stats.refills), (0, 0));
    assert_eq!((p.stats.search, f.stats.search), ("paper", "plain"));
    assert_eq!((p.stats.coarse, f.stats.coarse), (1, 1));
    let d = &default.legs[0];
    assert!(
        matches!(d.stats.search, "coarse" | "coarse_to_fine_fell_back"),
        "{}",
        d.stats.search
    );
    assert!((2..=4).contains(&d.stats.coarse), "C = {}", d.stats.coarse);
    assert!(
        d.stats.iterations < p.stats.iterations / 2,
        "{} vs {}",
        d.stats.iterations,
        p.stats.iterations
    );
    as_good_as_plain("Fig. 14", &default, &former);
}

/// With the factor left to rpar, a leg is planned by up to three searches and keeps the best
/// path by effort and cycle time: the first (guided, at the factor picked), the same factor
/// unguided, and, when that one found a path, one factor lower unguided. Every search is listed
/// and counted in `planning_ms`, the kept entry is the leg's path as recomputed from its
/// waypoints, and no other entry scores lower. Fig. 15's conveyor leg keeps the unguided route
/// at the same factor (the path of the default before the guide, 16.77 J); on Fig. 14 the guided
/// path stays the best (12.61 J against 18.11 and 15.81 J); with the guide set, the
/// search one factor lower is guided too and the unguided one is not tried. (The grid test
/// checks that a failed unguided search is not followed by another.)
#[test]
fn a_leg_keeps_the_best_of_the_searches_it_compares() {
    use rpar_core::dynamics::path_effort;
    use rpar_core::job::JobControl;
    use rpar_core::plan::{PlannerChoice, SearchTried, TaskPlan, path_duration, plan_task};
    let plan = |file: &str, task: &str, guide: Option<f64>| {
        let scene = Scene::load(Path::new(file)).expect(file);
        let (spec, qs) = scene
            .tasks
            .iter()
            .find(|(t, _)| t.name == task)
            .expect("the task");
        let mut settings = spec.settings.clone();
        if let PlannerChoice::Beam { guide: g, .. } = &mut settings.planner {
            *g = guide;
        }
        let v = Validator::new(&scene.robot, &scene.cfv, &[], CheckSettings::default());
        let plan = plan_task(&scene.robot, &v, qs, &settings, &JobControl::none())
            .unwrap_or_else(|(leg, e)| panic!("{file} {task} leg {leg}: {e}"));
        (scene, settings.speed, plan)
    };
    let kinds = |t: &[SearchTried]| t.iter().map(|s| (s.coarse, s.guided)).collect::<Vec<_>>();
    // The kept entry is the leg's path, and no entry with a path scores lower.
    let check = |what: &str, scene: &Scene, speed: f64, plan: &TaskPlan| {
        let (leg, post) = (&plan.legs[0], &plan.leg_waypoints[0]);
        let tried = &leg.stats.tried;
        let kept: Vec<_> = tried.iter().filter(|t| t.kept).collect();
        assert_eq!(kept.len(), 1, "{what}: {tried:?}");
        let path = kept[0].path.expect("the kept search found a path");
        let effort = path_effort(&scene.robot, post).effort;
        let duration = path_duration(&scene.robot, post, speed);
        assert!((path.effort - effort).abs() < 1e-9, "{what}: {tried:?}");
        assert!(
            (path.duration_s - duration).abs() < 1e-9,
            "{what}: {tried:?}"
        );
        assert_eq!(path.waypoints, post.len(), "{what}");
        assert_eq!(
            (leg.stats.coarse, leg.stats.guided),
            (kept[0].coarse, kept[0].guided)
        );
        let first = tried[0].path.expect("the first search found a path");
        let score = |p: rpar_core::plan::TriedPath| {
            p.effort / first.effort + p.duration_s / first.duration_s
        };
        for t in tried {
            if let Some(p) = t.path {
                assert!(score(p) >= score(path) - 1e-9, "{what}: {tried:?}");
            }
        }
        let sum: f64 = tried.iter().map(|t| t.planning_ms).sum();
        assert!(leg.stats.planning_ms >= sum - 1e-6, "{what}: {tried:?}");
    };
    let (scene, speed, conveyor) = plan("scenes/pick_place_miniature.ron", "to_conveyor", None);
    let tried = &conveyor.legs[0].stats.tried;
    assert_eq!(
        kinds(tried),
        [(4, true), (4, false), (3, false)],
        "{tried:?}"
    );
    assert!(tried[1].kept, "{tried:?}");
    check("Fig. 15, to the conveyor", &scene, speed, &conveyor);
    let (scene, speed, fig14) = plan("scenes/pick_place_full.ron", "transfer", None);
    let tried = &fig14.legs[0].stats.tried;
    assert_eq!(
        kinds(tried),
        [(4, true), (4, false), (3, false)],
        "{tried:?}"
    );
    assert!(tried[0].kept, "{tried:?}");
    check("Fig. 14", &scene, speed, &fig14);
    let (scene, speed, set) = plan("scenes/pick_place_miniature.ron", "to_conveyor", Some(32.0));
    let tried = &set.legs[0].stats.tried;
    assert_eq!(kinds(tried), [(4, true), (3, true)], "{tried:?}");
    check(
        "Fig. 15, to the conveyor, the guide set",
        &scene,
        speed,
        &set,
    );
}

/// Cancel stops a task while the other searches of a leg run, as it does during the first: the
/// task ends cancelled, not with the first search's path. Fig. 15's conveyor leg plans its first
/// search in 20 iterations (no search from the goal starts), so the first report whose
/// iteration goes back is the second search's first.
#[test]
fn a_cancel_during_the_other_searches_cancels_the_task() {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    use rpar_core::job::{JobControl, Progress};
    use rpar_core::plan::{PlanError, plan_task};
    let scene = Scene::load(Path::new("scenes/pick_place_miniature.ron")).expect("Fig. 15");
    let (spec, qs) = scene
        .tasks
        .iter()
        .find(|(t, _)| t.name == "to_conveyor")
        .expect("the conveyor task");
    let v = Validator::new(&scene.robot, &scene.cfv, &[], CheckSettings::default());
    let cancel = AtomicBool::new(false);
    let (last, at) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let progress = |p: &Progress| {
        if p.iteration < last.swap(p.iteration, Ordering::SeqCst) && !cancel.load(Ordering::SeqCst)
        {
            at.store(p.iteration, Ordering::SeqCst);
            cancel.store(true, Ordering::SeqCst);
        }
    };
    let control = JobControl {
        cancel: Some(&cancel),
        progress: Some(&progress),
    };
    match plan_task(&scene.robot, &v, qs, &spec.settings, &control) {
        Err((0, e)) => assert!(matches!(*e, PlanError::Cancelled { .. }), "{e}"),
        Err((leg, e)) => panic!("leg {leg}: {e}"),
        Ok(plan) => panic!("planned after Cancel: {:?}", plan.legs[0].stats.tried),
    }
    assert_eq!(
        at.load(Ordering::SeqCst),
        1,
        "cancelled as the second search began"
    );
}

/// The default's path after post-processing against the plain search's: its waypoints (the
/// program's lines and the robot's stops), cycle time, gravity effort and joint path length each
/// within 5 % of it, or better.
fn as_good_as_plain(
    what: &str,
    default: &rpar_core::plan::TaskPlan,
    plain: &rpar_core::plan::TaskPlan,
) {
    for (measure, d, p) in [
        (
            "waypoints",
            default.waypoints.len() as f64,
            plain.waypoints.len() as f64,
        ),
        ("cycle time", default.timed.duration, plain.timed.duration),
        ("gravity effort", default.effort.effort, plain.effort.effort),
        (
            "joint path length",
            default.joint_path_length,
            plain.joint_path_length,
        ),
    ] {
        assert!(
            d <= 1.05 * p,
            "{what}: the default's {measure} is {d:.3}, the plain search's {p:.3}"
        );
    }
}

/// Fig. 15's two legs and Fig. 14 on the UR5e (Fig. 14 on the PUMA is above): the default
/// search's paths are as good as the plain search's after post-processing, leg by leg.
#[test]
fn the_default_paths_are_as_good_as_the_plain_searchs() {
    use rpar_core::job::JobControl;
    use rpar_core::plan::{PlannerChoice, TaskSettings, plan_task};
    for file in [
        "scenes/pick_place_miniature.ron",
        "scenes/pick_place_ur5e.ron",
    ] {
        let scene = Scene::load(Path::new(file)).expect(file);
        for (i, (spec, qs)) in scene.tasks.iter().enumerate() {
            let settings = &spec.settings;
            let plain = TaskSettings {
                planner: match settings.planner.clone() {
                    PlannerChoice::Beam { k, eps_deg, .. } => PlannerChoice::Beam {
                        k,
                        eps_deg,
                        neighbourhood: Default::default(),
                        coarse: 1,
                        threads: 0,
                        backtrack: true,
                        search: Default::default(),
                        guide: None,
                    },
                    other => other,
                },
                ..settings.clone()
            };
            let v = Validator::new(&scene.robot, &scene.cfv, &[], CheckSettings::default());
            for (leg, ends) in qs.windows(2).enumerate() {
                let plan = |s: &TaskSettings| {
                    plan_task(&scene.robot, &v, ends, s, &JobControl::none()).expect("a path")
                };
                let (d, p) = (plan(settings), plan(&plain));
                assert!(
                    matches!(
                        d.legs[0].stats.search,
                        "coarse" | "coarse_to_fine_fell_back"
                    ),
                    "{}",
                    d.legs[0].stats.search
                );
                as_good_as_plain(&format!("{file} task {i} leg {leg}"), &d, &p);
            }
        }
    }
}

/// The programs of the case studies stop only where the task does: every mid-path waypoint of
/// Figs. 14 and 15 (and Fig. 14 on the UR5e) blends inside the CFV, so the report counts no
/// forced fine stop, and the leg's waypoints are no more than a programmer would write.
#[test]
fn case_study_programs_have_no_forced_fine_stop_and_few_waypoints() {
    for (scene, most) in [
        ("scenes/pick_place_full.ron", 5),
        ("scenes/pick_place_miniature.ron", 8),
        ("scenes/pick_place_ur5e.ron", 7),
    ] {
        let out = common::tmp("scenes_run_stops", scene.trim_start_matches("scenes/"));
        let (code, _, stderr) = common::run(&["run", scene, "--out", out.to_str().expect("utf-8")]);
        assert_eq!(code, 0, "{scene}: {stderr}");
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("report.json")).expect("report"),
        )
        .expect("json");
        for task in report["tasks"].as_array().expect("tasks") {
            let name = &task["name"];
            assert_eq!(task["forced_fine_stops"], 0, "{scene} {name}: {task}");
            assert_eq!(
                task["forced_fine_stops_at"].as_array().map(Vec::len),
                Some(0)
            );
            for leg in task["legs"].as_array().expect("legs") {
                let n = leg["waypoints"].as_u64().expect("waypoints");
                assert!(
                    n <= most,
                    "{scene} {name}: {n} waypoints in a leg (at most {most})"
                );
            }
        }
    }
}
