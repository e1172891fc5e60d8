//! "Compare robots" in the window, headless: the session is saved, the runner compares on it as
//! a job in this process, the table is the command line's own on the same file, and a
//! candidate's path loads with its robot at the simulate step, and the session comes back. A
//! placement search's progress counts cells, and Cancel stops it within 100 ms, writing nothing.

use bevy::prelude::*;
use rpar_compare::{CompareCommand, Comparison, RowStatus};
use rpar_schedule::{Notice, Step};
use serde_json::Value;

use crate::common::{run_json, tmp};
use crate::harness;

fn app(path: &str, dir: &std::path::Path) -> App {
    harness::scene_app_with(path, |app| {
        app.add_plugins(rpar_compare::ComparePlugin);
        app.insert_resource(Comparison::in_dir(dir.to_path_buf()));
    })
    .0
}

fn robot_name(app: &mut App) -> String {
    let w = app.world_mut();
    w.query::<&rpar_robot::Robot>()
        .single(w)
        .expect("one robot")
        .model
        .name
        .clone()
}

#[test]
fn the_window_compares_robots_on_the_session_and_plays_a_candidate() {
    let dir = tmp("compare_window", "run");
    let mut app = app("scenes/pick_place_full.ron", &dir);
    for r in ["irb120", "ur5e", "panda"] {
        app.world_mut()
            .write_message(CompareCommand::Toggle(r.into()));
    }
    app.world_mut().write_message(CompareCommand::Start);
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .resource::<Comparison>()
        .table
        .is_some()));
    let cmp = app.world().resource::<Comparison>().clone();
    let table = cmp.table.clone().expect("a table");
    // The command line on the session the window saved: the same rows.
    let (code, cli, err) = run_json(&[
        "compare",
        cmp.session_file().to_str().expect("utf-8"),
        "--robots",
        "irb120,ur5e,panda",
        "--out",
        tmp("compare_window", "cli").to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(table.best.as_deref(), cli["best"].as_str());
    let rows = cli["robots"].as_array().expect("rows");
    assert_eq!(table.robots.len(), 3);
    for (ours, theirs) in table.robots.iter().zip(rows) {
        assert_eq!(ours.robot, theirs["robot"].as_str().expect("robot"));
        assert_eq!(
            ours.status.as_str(),
            theirs["status"].as_str().expect("status")
        );
        let same = |a: Option<f64>, b: &Value| match (a, b.as_f64()) {
            (Some(x), Some(y)) => (x - y).abs() < 1e-9,
            (None, None) => true,
            _ => false,
        };
        let m = ours.run.as_ref();
        assert!(
            same(m.map(|m| m.cycle_s), &theirs["cycle_s"]),
            "{}",
            ours.robot
        );
        assert!(
            same(m.map(|m| m.effort), &theirs["effort"]),
            "{}",
            ours.robot
        );
    }
    assert_eq!(table.robots[0].status, RowStatus::Unreachable);
    assert!(
        table.robots[0]
            .why()
            .is_some_and(|w| w.contains("out of reach"))
    );
    // Play the Panda's path: its robot, at the simulate step, with the path it planned.
    app.world_mut()
        .write_message(CompareCommand::View(Some("panda".into())));
    assert!(harness::run_until(&mut app, |app| robot_name(app)
        == "panda"
        && *app.world().resource::<State<Step>>().get()
            == Step::Simulate));
    let folder = table.robots[2].folder.clone().expect("folder");
    let csv = std::fs::read_dir(&folder)
        .expect("folder")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("path_") && n.ends_with(".csv"))
        })
        .expect("the candidate's path");
    let (_, want) = rpar_core::io::read_path(&csv).expect("path");
    let w = app.world_mut();
    let plan = w.resource::<rpar_planner::CurrentPlan>().0.expect("a plan");
    let traj = w
        .get::<rpar_robot::Trajectory>(plan)
        .expect("its trajectory");
    assert_eq!(traj.q.len(), want.len());
    for (a, b) in traj.q.iter().zip(&want) {
        assert!((a - b).norm() < 1e-9);
    }
    assert_eq!(
        app.world().resource::<Comparison>().viewing.as_deref(),
        Some("panda")
    );
    // And back to the session's own robot.
    app.world_mut().write_message(CompareCommand::View(None));
    assert!(harness::run_until(&mut app, |app| robot_name(app) == "puma560"));
}

/// "Where to bolt it" in the window: the placement search runs on the saved session as a job,
/// its map is the command line's `placement.json` on the same file, and "Move the robot there"
/// bolts the robot at the best cell (the scene it loads is the search's `best.ron`).
#[test]
fn the_window_searches_placements_and_bolts_the_robot_at_the_best() {
    let dir = tmp("compare_window", "place");
    let mut app = app("scenes/pick_place_full.ron", &dir);
    app.world_mut()
        .write_message(CompareCommand::Toggle("puma560".into()));
    app.world_mut()
        .write_message(CompareCommand::Place(rpar_compare::PlaceSearch {
            robot: "puma560".into(),
            // One row of two cells: one out of reach, one the best.
            area: [-0.2, -0.1, 0.0, -0.1],
            step: 0.2,
            yaw_step_deg: 180.0,
        }));
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .resource::<Comparison>()
        .placement
        .is_some()));
    let cmp = app.world().resource::<Comparison>().clone();
    let map = cmp.placement.clone().expect("a map");
    let (code, cli, err) = run_json(&[
        "compare",
        cmp.session_file().to_str().expect("utf-8"),
        "--robots",
        "puma560",
        "--place",
        "-0.2,-0.1,0.0,-0.1,0.2,180",
        "--out",
        tmp("compare_window", "place_cli").to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    let cells = cli["cells"].as_array().expect("cells");
    assert_eq!(map.cells.len(), cells.len());
    assert_eq!(map.cells.len(), 2);
    assert!(
        map.cells.iter().any(|c| c.best().is_none()),
        "a cell out of reach"
    );
    for (ours, theirs) in map.cells.iter().zip(cells) {
        assert_eq!(Some(ours.x), theirs["x"].as_f64());
        assert_eq!(Some(ours.y), theirs["y"].as_f64());
        assert_eq!(ours.best().map(|b| b.1), theirs["cycle_s"].as_f64());
    }
    let best = &map.cells[map.best_cell.expect("a best cell")];
    assert_eq!(Some(best.x), cli["best"]["x"].as_f64());
    assert_eq!(Some(best.y), cli["best"]["y"].as_f64());
    app.world_mut()
        .write_message(CompareCommand::UseBestPlacement);
    let yaw = best.best().expect("a yaw").0.to_radians();
    assert!(harness::run_until(&mut app, |app| {
        let w = app.world_mut();
        let Ok(r) = w.query::<&rpar_robot::Robot>().single(w) else {
            return false;
        };
        let t = r.model.mount.translation.vector;
        let (_, _, y) = r.model.mount.rotation.euler_angles();
        (t.x - best.x).abs() < 1e-9
            && (t.y - best.y).abs() < 1e-9
            && (y - yaw)
                .rem_euclid(std::f64::consts::TAU)
                .min((yaw - y).rem_euclid(std::f64::consts::TAU))
                < 1e-9
    }));
}

/// A placement search of the whole bench, cancelled while it runs: its progress counts cells
/// (every cell of the grid, with the one running named), and Cancel ends the job within 100 ms
/// of the click, leaving no map, chart or best scene behind.
#[test]
fn a_cancelled_placement_search_counts_cells_and_stops_within_100_ms_writing_nothing() {
    let dir = tmp("compare_window", "cancel");
    let mut app = app("scenes/pick_place_full.ron", &dir);
    app.world_mut()
        .write_message(CompareCommand::Toggle("puma560".into()));
    // 9 × 9 cells, 4 yaws each: far longer than the test waits.
    app.world_mut()
        .write_message(CompareCommand::Place(rpar_compare::PlaceSearch {
            robot: "puma560".into(),
            area: [-0.4, -0.4, 0.4, 0.4],
            step: 0.1,
            yaw_step_deg: 90.0,
        }));
    assert!(harness::run_until(&mut app, |app| {
        app.world()
            .resource::<Comparison>()
            .progress
            .as_ref()
            .is_some_and(|s| !s.progress.running.is_empty())
    }));
    let status = app
        .world()
        .resource::<Comparison>()
        .progress
        .clone()
        .expect("running");
    assert_eq!(status.progress.unit, rpar_run::Unit::Cells);
    assert_eq!(status.progress.total, 81, "{status:?}");
    assert!(status.progress.done < 81);
    assert!(
        status.progress.running[0].starts_with('('),
        "a cell: {status:?}"
    );
    let clicked = std::time::Instant::now();
    app.world_mut().write_message(CompareCommand::Cancel);
    let mut stopped = None;
    while clicked.elapsed() < std::time::Duration::from_secs(5) {
        app.update();
        if app.world().resource::<Comparison>().running.is_none() {
            stopped = Some(clicked.elapsed());
            break;
        }
    }
    let stopped = stopped.expect("the job ended");
    assert!(
        stopped < std::time::Duration::from_millis(100),
        "stopped after {stopped:?}"
    );
    let cmp = app.world().resource::<Comparison>();
    assert_eq!(cmp.message, Some(Notice::Failed("cancelled".into())));
    assert!(cmp.placement.is_none() && cmp.progress.is_none());
    for f in ["placement.json", "placement.png", "best.ron"] {
        assert!(!cmp.place_dir().join(f).exists(), "{f} was written");
    }
}
