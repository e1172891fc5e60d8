//! The `rpar plan` contract through the real binary: the timed path CSV and the report, exit 3
//! with the closest approach when no path exists, exit 2 for bad input, nothing half-written;
//! and `rpar export`, which turns such a CSV into each robot program format.

use std::path::{Path, PathBuf};

use rpar_core::Joints;
use rpar_core::cfv::{Cfv, ContainSettings};
use rpar_core::scenario::reference_task;
use serde_json::Value;

use crate::common;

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

/// `rpar plan --cfv CFV --start A --goal B [EXTRA…] --out OUT`.
fn plan(cfv: &Path, a: &Joints, b: &Joints, extra: &[&str], out: &Path) -> (i32, Value, String) {
    let (a, b) = (qs(a), qs(b));
    let mut args = vec![
        "plan",
        "--cfv",
        cfv.to_str().expect("utf8"),
        "--start",
        &a,
        "--goal",
        &b,
    ];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().expect("utf8")]);
    rpar(&args)
}

#[test]
fn plans_the_reference_task_with_both_planners() {
    let (robot, a, b, cfv) = reference_task().expect("task");
    let cfv_path = tmp("tube.json");
    cfv.save(&cfv_path).expect("save");
    for planner in ["beam", "rrt-connect"] {
        let out = tmp(&format!("path-{planner}.csv"));
        let report = tmp(&format!("report-{planner}.json"));
        let (code, rep, err) = plan(
            &cfv_path,
            &a,
            &b,
            &[
                "--planner",
                planner,
                "--report",
                report.to_str().expect("utf8"),
            ],
            &out,
        );
        assert_eq!(code, 0, "{planner}: {err}");
        for key in [
            "status",
            "planner",
            "iterations",
            "expanded",
            "validity_checks",
            "planning_ms",
            "refills",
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
    let (code, rep, err) = plan(&cfv_path, &a, &b, &["--max-iterations", "400"], &out);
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
    let (code, _, err) = plan(&cfv_path, &a, &b, &["--eps", "0.1,0.2"], &out);
    assert_eq!(code, 2);
    assert!(err.contains("--eps"), "{err}");
    let outside = Joints::from([2.5, 0.3, -0.5, 0.0, 0.5, 0.0]);
    let (code, rep, err) = plan(&cfv_path, &outside, &b, &[], &out);
    assert_eq!(code, 3);
    assert_eq!(rep["status"], "start_invalid");
    assert!(err.contains("start configuration is invalid"), "{err}");
}

/// A `ur5e` path of four waypoints timed under its limits, written as rpar writes paths.
fn ur_csv(name: &str) -> (PathBuf, Vec<Joints>, Vec<f64>) {
    let robot = rpar_core::RobotModel::load("ur5e").expect("ur5e");
    let h = robot.home;
    let mut w = vec![h; 4];
    w[1][0] += 0.5;
    w[2][0] += 0.5;
    w[2][2] -= 0.4;
    w[3][3] += 0.6;
    w[3][5] -= 0.8;
    let timed = rpar_core::plan::time_parameterise(&robot, &w, 0.01, 1.0);
    let path = tmp(name);
    std::fs::write(&path, rpar_core::io::path_csv(&timed.t, &timed.q)).expect("write");
    (path, w, timed.waypoint_times)
}

/// `rpar export` of `path` for `robot` in `format` into `out`.
fn export(
    path: &std::path::Path,
    robot: &str,
    format: &str,
    out: &std::path::Path,
) -> (i32, Value, String) {
    rpar(&[
        "export",
        "--path",
        path.to_str().expect("utf-8"),
        "--robot",
        robot,
        "--format",
        format,
        "--out",
        out.to_str().expect("utf-8"),
    ])
}

#[test]
fn export_reduces_a_sampled_path_to_its_waypoints_in_every_format() {
    let (csv, w, t) = ur_csv("ur_path.csv");
    for (format, file) in [
        ("urscript", "p.script"),
        ("ros2", "p.ros2.yaml"),
        ("moveit", "p.moveit.yaml"),
        ("fanuc", "p.ls"),
        ("rapid", "p.mod"),
        ("krl", "p.src"),
        ("json", "p.json"),
        ("csv", "p.csv"),
    ] {
        let out = tmp(file);
        let (code, report, err) = export(&csv, "ur5e", format, &out);
        assert_eq!(code, 0, "{format}: {err}");
        assert_eq!(report["waypoints"], w.len(), "{format}");
        assert!(out.is_file(), "{format}");
    }
    // The waypoint CSV is the original waypoints at their times, found from the samples.
    let rows = rpar_core::io::read_csv(&tmp("p.csv"), &["t", "q1", "q2", "q3", "q4", "q5", "q6"])
        .expect("csv");
    assert_eq!(rows.len(), w.len());
    for ((_, r), (wq, wt)) in rows.iter().zip(w.iter().zip(&t)) {
        assert!((r[0] - wt).abs() < 1e-6);
        for j in 0..6 {
            assert!((r[j + 1] - wq[j]).abs() < 1e-8);
        }
    }
    assert!(tmp("p.dat").is_file(), "KRL's .dat beside the .src");
}

#[test]
fn export_refuses_what_a_format_cannot_express_and_writes_nothing() {
    let robot = rpar_core::RobotModel::load("panda").expect("panda");
    let path = tmp("panda.csv");
    std::fs::write(
        &path,
        rpar_core::io::path_csv(&[0.0, 1.0], &[robot.home, robot.home]),
    )
    .expect("write");
    let out = tmp("panda.mod");
    let (code, _, err) = export(&path, "panda", "rapid", &out);
    assert_eq!(code, 2);
    assert!(err.contains("7 joints"), "{err}");
    assert!(!out.exists());
    // A path for another joint count names the file and what it expected.
    let (csv, _, _) = ur_csv("six.csv");
    let (code, _, err) = export(&csv, "panda", "ros2", &out);
    assert_eq!(code, 2);
    assert!(err.contains("six.csv") && err.contains("q7"), "{err}");
    let (code, _, err) = export(&csv, "ur5e", "kuka", &out);
    assert_eq!(code, 2);
    assert!(err.contains("urscript"), "{err}");
    assert!(!out.exists());
}

#[test]
fn threads_change_the_time_taken_not_the_path() {
    let (_, a, b, cfv) = reference_task().expect("task");
    let cfv_path = tmp("tube-threads.json");
    cfv.save(&cfv_path).expect("save");
    let plan = |threads: &str| {
        let out = tmp(&format!("path-threads-{threads}.csv"));
        let (code, rep, err) = plan(&cfv_path, &a, &b, &["--threads", threads], &out);
        assert_eq!(code, 0, "--threads {threads}: {err}");
        (std::fs::read_to_string(&out).expect("csv"), rep)
    };
    let (one, r1) = plan("1");
    for threads in ["2", "0"] {
        let (csv, r) = plan(threads);
        assert_eq!(csv, one, "--threads {threads}: another path");
        assert_eq!(r["iterations"], r1["iterations"]);
    }
}

/// `RPAR_THREADS` says what `--threads 0` means (the report names the count; the path is the
/// same), and a value that is no thread count is refused before anything is written.
#[test]
fn the_threads_variable_sets_what_threads_0_means() {
    let (_, a, b, cfv) = reference_task().expect("task");
    let cfv_path = tmp("tube-threads-var.json");
    cfv.save(&cfv_path).expect("save");
    let (a, b) = (qs(&a), qs(&b));
    let plan = |var: &str, threads: &str| {
        let out = tmp(&format!("path-threads-var-{var}-{threads}.csv"));
        let _ = std::fs::remove_file(&out);
        let run = std::process::Command::new(env!("CARGO_BIN_EXE_rpar"))
            .env("RPAR_THREADS", var)
            .args(["plan", "--cfv", cfv_path.to_str().expect("utf8")])
            .args(["--start", &a, "--goal", &b, "--threads", threads])
            .args(["--out", out.to_str().expect("utf8")])
            .output()
            .expect("run rpar");
        let report: Value = serde_json::from_slice(&run.stdout).unwrap_or(Value::Null);
        let stderr = String::from_utf8_lossy(&run.stderr).to_string();
        let csv = std::fs::read_to_string(&out).ok();
        (run.status.code(), report, stderr, csv)
    };
    let (code, one, err, one_csv) = plan("1", "1");
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(one["legs"][0]["threads"], 1, "{one}");
    for n in [1, 3] {
        let (code, rep, err, csv) = plan(&n.to_string(), "0");
        assert_eq!(code, Some(0), "RPAR_THREADS={n}: {err}");
        assert_eq!(rep["legs"][0]["threads"], n, "{rep}");
        assert_eq!(csv, one_csv, "RPAR_THREADS={n}: another path");
    }
    // A count set on the command line wins over the variable.
    let (_, rep, _, _) = plan("3", "2");
    assert_eq!(rep["legs"][0]["threads"], 2, "{rep}");
    for bad in ["0", "two", "-2"] {
        let (code, _, err, csv) = plan(bad, "0");
        assert_eq!(code, Some(2), "RPAR_THREADS={bad}: {err}");
        assert!(
            err.contains(&format!("RPAR_THREADS=\"{bad}\"")) && err.contains("1 or more"),
            "{err}"
        );
        assert_eq!(csv, None, "RPAR_THREADS={bad}: nothing written");
    }
}

/// A beam of one dies in the tube, as the paper's search does with `--no-backtrack` (exit 3,
/// "beam exhausted", no path file); by default it goes on from the frontier and finds a path,
/// and the report says how often it drew from there, and whether the CFV's guide ranked.
#[test]
fn a_narrow_beam_goes_on_from_the_frontier_unless_told_not_to() {
    let (_, a, b, cfv) = reference_task().expect("task");
    let cfv_path = tmp("tube-backtrack.json");
    cfv.save(&cfv_path).expect("save");
    let out = tmp("path-no-backtrack.csv");
    let (code, rep, err) = plan(&cfv_path, &a, &b, &["--beam", "1", "--no-backtrack"], &out);
    assert_eq!(code, 3, "{err}");
    assert_eq!(rep["status"], "beam_exhausted", "{rep}");
    assert!(!out.exists(), "no path file on failure");
    // Unguided, as the paper ranks: guided by the CFV, a beam of one does not die in the tube.
    let out = tmp("path-backtrack.csv");
    let (code, rep, err) = plan(&cfv_path, &a, &b, &["--beam", "1", "--guide", "0"], &out);
    assert_eq!(code, 0, "{err}");
    assert_eq!(rep["status"], "found");
    assert!(rep["refills"].as_u64().expect("refills") > 0, "{rep}");
    assert_eq!(rep["legs"][0]["guided"], false, "{rep}");
    assert!(out.exists());
    // Guided, as by default: the report says so.
    let out = tmp("path-guided.csv");
    let (code, rep, err) = plan(&cfv_path, &a, &b, &["--beam", "1"], &out);
    assert_eq!(code, 0, "{err}");
    assert_eq!(rep["legs"][0]["guided"], true, "{rep}");
    // Each search compared for the leg is listed, the first being the guided one, and exactly
    // one is kept, whose ranking is the leg's.
    let tried = rep["legs"][0]["tried"].as_array().expect("tried");
    assert!(tried.len() >= 2, "{rep}");
    assert_eq!(tried[0]["guided"], true, "{rep}");
    let kept: Vec<_> = tried.iter().filter(|t| t["kept"] == true).collect();
    assert_eq!(kept.len(), 1, "{rep}");
    assert_eq!(kept[0]["guided"], rep["legs"][0]["guided"], "{rep}");
}
