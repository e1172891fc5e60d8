//! "Compare robots" in the window, headless: the session is saved, `rpar compare` runs on it as
//! a job, the table is the command line's own on the same file, and a candidate's path loads
//! with its robot at the simulate step, and the session comes back.

use bevy::prelude::*;
use rpar_compare::{CompareCommand, CompareExe, Comparison};
use rpar_schedule::Step;
use serde_json::Value;

use crate::common::{run_json, tmp};
use crate::harness;

fn app(path: &str, dir: &std::path::Path) -> App {
    harness::scene_app_with(path, |app| {
        app.add_plugins(rpar_compare::ComparePlugin);
        app.insert_resource(CompareExe(env!("CARGO_BIN_EXE_rpar").into()));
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
    let table = cmp.table.clone().expect("done").expect("a table");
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
    assert_eq!(table.rows.len(), 3);
    for (ours, theirs) in table.rows.iter().zip(rows) {
        assert_eq!(ours.robot, theirs["robot"].as_str().expect("robot"));
        assert_eq!(ours.status, theirs["status"].as_str().expect("status"));
        let same = |a: Option<f64>, b: &Value| match (a, b.as_f64()) {
            (Some(x), Some(y)) => (x - y).abs() < 1e-9,
            (None, None) => true,
            _ => false,
        };
        assert!(same(ours.cycle_s, &theirs["cycle_s"]), "{}", ours.robot);
        assert!(same(ours.effort, &theirs["effort"]), "{}", ours.robot);
    }
    assert_eq!(table.rows[0].status, "unreachable");
    assert!(
        table.rows[0]
            .why
            .as_deref()
            .is_some_and(|w| w.contains("out of reach"))
    );
    // Play the Panda's path: its robot, at the simulate step, with the path it planned.
    app.world_mut()
        .write_message(CompareCommand::View(Some("panda".into())));
    assert!(harness::run_until(&mut app, |app| robot_name(app)
        == "panda"
        && *app.world().resource::<State<Step>>().get()
            == Step::Simulate));
    let folder = table.rows[2].folder.clone().expect("folder");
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
    let map = cmp.placement.clone().expect("done").expect("a map");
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
        map.cells.iter().any(|c| c.best.is_none()),
        "a cell out of reach"
    );
    for (ours, theirs) in map.cells.iter().zip(cells) {
        assert_eq!(Some(ours.x), theirs["x"].as_f64());
        assert_eq!(Some(ours.y), theirs["y"].as_f64());
        assert_eq!(ours.best.map(|b| b.1), theirs["cycle_s"].as_f64());
    }
    let best = &map.cells[map.best.expect("a best cell")];
    assert_eq!(Some(best.x), cli["best"]["x"].as_f64());
    assert_eq!(Some(best.y), cli["best"]["y"].as_f64());
    app.world_mut()
        .write_message(CompareCommand::UseBestPlacement);
    let yaw = best.best.expect("a yaw").0.to_radians();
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
