//! "Compare robots": Compare is refused until a robot is ticked, a tick is sent as a toggle,
//! a running comparison shows its progress and can be cancelled, and the table names the best
//! and offers to play each robot that did every task (not the others), and to go back.

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use rpar_compare::{
    CompareCommand, CompareRow, CompareTable, JobStatus, PlaceSearch, PlacementCell, PlacementMap,
    RowStatus,
};
use rpar_run::report::{BestCell, GridReport, Measures, Unreachable};
use rpar_run::{Progress, Unit};
use rpar_ui::compare::{CompareView, PlaceForm, compare_panel};

struct Panel {
    ticked: Vec<String>,
    progress: Option<JobStatus>,
    table: Option<CompareTable>,
    viewing: Option<String>,
    placement: Option<PlacementMap>,
    form: PlaceForm,
    sent: Vec<CompareCommand>,
}

fn robots() -> Vec<String> {
    ["puma560", "irb120", "ur5e", "panda"]
        .map(String::from)
        .to_vec()
}

fn harness(state: Panel) -> Harness<'static, Panel> {
    Harness::new_ui_state(
        |ui, s: &mut Panel| {
            let names = robots();
            let view = CompareView {
                robots: &names,
                ticked: &s.ticked,
                progress: s.progress.as_ref(),
                table: s.table.as_ref(),
                viewing: s.viewing.as_deref(),
                message: None,
                placement: s.placement.as_ref(),
            };
            let out = compare_panel(ui, &view, &mut s.form);
            s.sent.extend(out);
        },
        state,
    )
}

fn panel() -> Panel {
    Panel {
        ticked: Vec::new(),
        progress: None,
        table: None,
        viewing: None,
        placement: None,
        form: PlaceForm::default(),
        sent: Vec::new(),
    }
}

fn measures(cycle: f64) -> Measures {
    Measures {
        legs_found: 1,
        legs: 1,
        planning_ms: 20.0,
        cycle_s: cycle,
        joint_path_rad: 1.0,
        effort: 10.0 * cycle,
        peak_torque_nm: vec![0.0; 6],
        torque_limits_nm: vec![None; 6],
        peak_torque_ratio: None,
        peak_torque_joint: None,
        min_manipulability: None,
        min_clearance_m: None,
        curves_followed: 0,
        curves: 0,
    }
}

fn row(robot: &str, status: RowStatus, cycle: Option<f64>) -> CompareRow {
    CompareRow {
        robot: robot.into(),
        status,
        error: None,
        title: None,
        configurations_reachable: vec![status != RowStatus::Unreachable],
        unreachable: (status == RowStatus::Unreachable)
            .then(|| Unreachable {
                task: "transfer".into(),
                configuration: 0,
                reachable: false,
                why: "out of reach".into(),
            })
            .into_iter()
            .collect(),
        folder: None,
        run: cycle.map(measures),
    }
}

#[test]
fn compare_waits_for_a_tick_and_runs_with_progress_until_cancelled() {
    let mut h = harness(panel());
    h.run();
    assert!(h.get_by_label("Compare").accesskit_node().is_disabled());
    h.get_by_label("ur5e").click();
    h.run();
    assert_eq!(h.state().sent, vec![CompareCommand::Toggle("ur5e".into())]);
    h.state_mut().ticked = vec!["ur5e".into(), "panda".into()];
    h.state_mut().sent.clear();
    h.run();
    h.get_by_label("Compare").click();
    h.run();
    assert_eq!(h.state().sent, vec![CompareCommand::Start]);
    h.state_mut().progress = Some(JobStatus {
        progress: Progress {
            done: 1,
            total: 2,
            unit: Unit::Robots,
            running: vec!["panda".into()],
        },
        elapsed: 0.8,
    });
    h.state_mut().sent.clear();
    // The spinner repaints every frame: step the harness rather than run it to rest.
    h.run_steps(2);
    assert!(
        h.query_by_label("Compare").is_none(),
        "no second start while running"
    );
    h.get_by_label("1 of 2 robots done · 0.8 s");
    h.get_by_label("running panda");
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    assert_eq!(h.state().sent, vec![CompareCommand::Cancel]);
}

#[test]
fn the_table_names_the_best_and_plays_the_robots_that_did_every_task() {
    let mut state = panel();
    state.table = Some(CompareTable {
        scene: "session.ron".into(),
        robots: vec![
            row("irb120", RowStatus::Unreachable, None),
            row("ur5e", RowStatus::Ok, Some(2.59)),
            row("panda", RowStatus::Ok, Some(1.33)),
        ],
        best: Some("panda".into()),
    });
    let mut h = harness(state);
    h.run();
    h.get_by_label("panda ★");
    h.get_by_label_contains("best (every task, shortest cycle, then least effort): panda");
    assert!(
        h.query_by_label("play irb120").is_none(),
        "an unreachable robot has no path"
    );
    h.get_by_label("play ur5e").click();
    h.run();
    assert_eq!(
        h.state().sent,
        vec![CompareCommand::View(Some("ur5e".into()))]
    );
    // Playing the UR5e: its button is off, and the way back is offered.
    h.state_mut().viewing = Some("ur5e".into());
    h.state_mut().sent.clear();
    h.run();
    assert!(h.get_by_label("play ur5e").accesskit_node().is_disabled());
    h.get_by_label("Back to the session's robot").click();
    h.run();
    assert_eq!(h.state().sent, vec![CompareCommand::View(None)]);
}

#[test]
fn a_placement_search_needs_one_robot_and_offers_its_best_cell() {
    let mut h = harness(panel());
    h.run();
    assert!(
        h.get_by_label("Search placements")
            .accesskit_node()
            .is_disabled()
    );
    h.state_mut().ticked = vec!["puma560".into()];
    h.state_mut().form.step = 0.2;
    h.run();
    h.get_by_label("Search placements of puma560").click();
    h.run();
    assert_eq!(
        h.state().sent,
        vec![CompareCommand::Place(PlaceSearch {
            robot: "puma560".into(),
            area: [-0.4, -0.4, 0.4, 0.4],
            step: 0.2,
            yaw_step_deg: 90.0,
        })]
    );
    // Two robots ticked: which one would it be? Refused.
    h.state_mut().ticked.push("ur5e".into());
    h.run();
    assert!(
        h.get_by_label("Search placements")
            .accesskit_node()
            .is_disabled()
    );
    // A map: its best cell named, and the move offered.
    h.state_mut().sent.clear();
    h.state_mut().placement = Some(PlacementMap {
        robot: "puma560".into(),
        grid: GridReport {
            x0: -0.2,
            y0: 0.0,
            x1: 0.2,
            y1: 0.0,
            step: 0.2,
            yaw_step_deg: 90.0,
        },
        z: 0.0,
        placements_tried: 12,
        placements_planned: 4,
        placements_pruned: 4,
        cells: vec![
            PlacementCell {
                x: -0.2,
                y: 0.0,
                yaw_deg: None,
                why: Some("out of reach".into()),
                cycle_at_least_s: None,
                yaws_pruned: 0,
                run: None,
            },
            PlacementCell {
                x: 0.0,
                y: 0.0,
                yaw_deg: Some(90.0),
                why: None,
                cycle_at_least_s: None,
                yaws_pruned: 0,
                run: Some(measures(2.2)),
            },
            PlacementCell {
                x: 0.2,
                y: 0.0,
                yaw_deg: None,
                why: Some("pruned".into()),
                cycle_at_least_s: Some(2.9),
                yaws_pruned: 4,
                run: None,
            },
        ],
        best_cell: Some(1),
        best: Some(BestCell {
            x: 0.0,
            y: 0.0,
            yaw_deg: 90.0,
            cycle_s: 2.2,
        }),
        best_scene: Some("best.ron".into()),
    });
    h.run();
    h.get_by_label_contains(
        "1 of 3 cells do every task (1 more not planned: they cannot beat the best, grey); best \
         at (0.00, 0.00) m, yaw 90°, 2.20 s",
    );
    h.get_by_label("Move the robot there").click();
    h.run();
    assert_eq!(h.state().sent, vec![CompareCommand::UseBestPlacement]);
}
