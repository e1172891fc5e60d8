//! The `rpar plan` contract through the real binary: the timed path CSV and the report, exit 3
//! with the closest approach when no path exists, exit 2 for bad input, nothing half-written.

use std::path::PathBuf;

use rpar_core::Joints;
use rpar_core::cfv::{Cfv, ContainSettings};
use rpar_core::scenario::reference_task;
use serde_json::Value;

mod common;

fn rpar(args: &[&str]) -> (i32, Value, String) {
    common::run_json(args)
}

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-plan", name)
}

fn qs(q: &Joints) -> String {
    q.iter()
        .map(|v| format!("{v:.17}"))
        .collect::<Vec<_>>()
        .join(",")
}

#[test]
fn plans_the_reference_task_with_both_planners() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let cfv_path = tmp("tube.json");
    cfv.save(&cfv_path).expect("save");
    for planner in ["beam", "rrt-connect"] {
        let out = tmp(&format!("path-{planner}.csv"));
        let report = tmp(&format!("report-{planner}.json"));
        let (code, rep, err) = rpar(&[
            "plan",
            "--cfv",
            cfv_path.to_str().expect("utf8"),
            "--start",
            &qs(&a),
            "--goal",
            &qs(&b),
            "--planner",
            planner,
            "--out",
            out.to_str().expect("utf8"),
            "--report",
            report.to_str().expect("utf8"),
        ]);
        assert_eq!(code, 0, "{planner}: {err}");
        for key in [
            "status",
            "planner",
            "iterations",
            "expanded",
            "validity_checks",
            "planning_ms",
            "waypoints",
            "joint_path_length",
            "cost",
            "effort",
        ] {
            assert!(rep.get(key).is_some(), "{planner}: report has {key}");
        }
        let on_disk: Value =
            serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("json");
        assert_eq!(on_disk["status"], "found");
        let text = std::fs::read_to_string(&out).expect("csv");
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,q1,q2,q3,q4,q5,q6"));
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
            .collect();
        assert!(rows.len() > 10);
        let first = Joints::from_slice(&rows[0][1..]);
        let last = Joints::from_slice(&rows[rows.len() - 1][1..]);
        assert!(
            (first - a).norm() < 1e-12 && (last - b).norm() < 1e-12,
            "exact start and goal"
        );
        let loaded = Cfv::load(&cfv_path).expect("load");
        let ee = &robot.end_effector;
        for (i, r) in rows.iter().enumerate() {
            if i > 0 {
                assert!(r[0] > rows[i - 1][0], "time increases");
            }
            let q = Joints::from_slice(&r[1..]);
            assert!(robot.within_limits(&q, 1e-12));
            let c = loaded.contains_cylinder(
                &robot.end_effector_pose(&q),
                ee.radius,
                ee.length,
                &ContainSettings::default(),
            );
            assert!(c.inside, "{planner}: row {i} leaves the CFV");
        }
    }
}

#[test]
fn no_path_exits_3_and_bad_input_exits_2() {
    let (_, a, b, cfv) = reference_task().expect("task");
    let n = cfv.len();
    let gapped = Cfv::from_spheres(
        cfv.spheres()
            .iter()
            .enumerate()
            .filter(|(i, _)| *i < n / 3 || *i > 2 * n / 3)
            .map(|(_, s)| *s)
            .collect(),
    );
    let cfv_path = tmp("gap.ron");
    gapped.save(&cfv_path).expect("save");
    let out = tmp("never.csv");
    let (code, rep, err) = rpar(&[
        "plan",
        "--cfv",
        cfv_path.to_str().expect("utf8"),
        "--start",
        &qs(&a),
        "--goal",
        &qs(&b),
        "--max-iterations",
        "400",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(
        matches!(
            rep["status"].as_str(),
            Some("beam_exhausted" | "iteration_limit" | "time_limit")
        ),
        "{rep}"
    );
    assert!(rep["closest"]["distance"].as_f64().expect("distance") > 0.0);
    assert!(!out.exists(), "no path file on failure");
    let (code, _, err) = rpar(&[
        "plan",
        "--cfv",
        cfv_path.to_str().expect("utf8"),
        "--start",
        &qs(&a),
        "--goal",
        &qs(&b),
        "--eps",
        "0.1,0.2",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--eps"), "{err}");
    let outside = Joints::from([2.5, 0.3, -0.5, 0.0, 0.5, 0.0]);
    let (code, rep, err) = rpar(&[
        "plan",
        "--cfv",
        cfv_path.to_str().expect("utf8"),
        "--start",
        &qs(&outside),
        "--goal",
        &qs(&b),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 3);
    assert_eq!(rep["status"], "start_invalid");
    assert!(err.contains("start configuration is invalid"), "{err}");
}
