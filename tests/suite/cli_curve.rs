//! The Class II commands through the real binary: `rpar demos` → `rpar learn` → `rpar follow`,
//! checked against the known curve and the CFV; failures exit 3 with where and why.

use std::path::PathBuf;

use nalgebra::{Point3, Vector3};
use rpar_core::cfv::{Cfv, ContainSettings, Sphere};
use rpar_core::curve::synth::{KnownCurve, Shape};
use rpar_core::follow::{rotation_minimising_frames, start_frame, tangents};
use rpar_core::{Joints, RobotModel};
use serde_json::Value;

use crate::common;

fn rpar(args: &[&str]) -> (i32, Value, String) {
    common::run_json(args)
}

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-curve", name)
}

fn read_rows(path: &PathBuf) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .expect("csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect()
}

#[test]
fn demos_learn_follow() {
    let s = |p: &PathBuf| p.to_str().expect("utf8").to_string();
    let demos = tmp("demos.csv");
    let (code, _, err) = rpar(&[
        "demos",
        "--shape",
        "letters-ar",
        "--count",
        "3",
        "--noise",
        "0.001",
        "--origin",
        "0.4,-0.05,0.0",
        "--out",
        &s(&demos),
    ]);
    assert_eq!(code, 0, "{err}");
    let curve = tmp("curve.csv");
    let report = tmp("learn.json");
    let (code, rep, err) = rpar(&[
        "learn",
        "--demos",
        &s(&demos),
        "--out",
        &s(&curve),
        "--report",
        &s(&report),
    ]);
    assert_eq!(code, 0, "{err}");
    // The report on stdout is the one written.
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("json");
    assert_eq!(written, rep);
    assert_eq!(rep["status"], "learned");
    assert_eq!(rep["points"], 600, "3 demonstrations of 200 points");
    assert_eq!(rep["rejected"].as_array().map(Vec::len), Some(0), "{rep}");
    // The evidence framework keeps the hidden layer of the largest evidence it tried.
    let tried = rep["hidden_tried"].as_array().expect("hidden_tried");
    let best = tried
        .iter()
        .max_by(|x, y| x[1].as_f64().partial_cmp(&y[1].as_f64()).expect("evidence"))
        .expect("a size tried");
    let hidden = rep["hidden"].as_f64().expect("hidden");
    assert_eq!(best[0].as_f64(), Some(hidden), "{rep}");
    // γ, the well-determined parameters, lies between 0 and the weights of a 1-H-3 network.
    let weights = 5.0 * hidden + 3.0;
    let gamma = rep["gamma"].as_f64().expect("gamma");
    assert!(
        gamma > 0.0 && gamma < weights,
        "γ {gamma} of {weights} weights"
    );
    // β is the noise's precision: the noise it gives is the demonstrations' (1 mm), within
    // the spread of three traces.
    let beta = rep["beta"].as_f64().expect("beta");
    let sd = rep["noise_sd"].as_f64().expect("noise_sd");
    assert!((sd - beta.powf(-0.5)).abs() < 1e-12, "σ = β^-½");
    assert!((0.25e-3..1.5e-3).contains(&sd), "noise {sd} m against 1 mm");
    assert!(rep["alpha"].as_f64().is_some_and(|a| a > 0.0), "{rep}");
    let rows = read_rows(&curve);
    assert_eq!(rep["samples"].as_u64(), Some(rows.len() as u64));
    assert!(
        rows.iter()
            .all(|r| r.len() == 7 && r[4] > 0.0 && r[5] > 0.0 && r[6] > 0.0)
    );
    let truth = KnownCurve::new(Shape::LettersAr, Vector3::new(0.4, -0.05, 0.0));
    let pts: Vec<Vector3<f64>> = rows
        .iter()
        .map(|r| Vector3::new(r[1], r[2], r[3]))
        .collect();
    let rms =
        (pts.iter().map(|p| truth.distance(p).powi(2)).sum::<f64>() / pts.len() as f64).sqrt();
    assert!(rms < 0.0015, "learned curve RMS {rms} m");
    // Its length is the true curve's, and the sampled polyline's.
    let length = rep["length"].as_f64().expect("length");
    let polyline: f64 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    assert!(
        (length - truth.length()).abs() < 0.02 * truth.length(),
        "{length} m against the true {} m",
        truth.length()
    );
    assert!(
        (length - polyline).abs() < 0.01 * length,
        "{length} m against {polyline} m"
    );
    // A CFV painted on the probe side of the learned curve.
    // Straight above: for a planar curve the frame keeps X on the plane normal.
    let probe = pts[0] + Vector3::new(0.0, 0.0, 0.3);
    let tan = tangents(&pts);
    let frames = rotation_minimising_frames(
        &pts,
        &tan,
        &start_frame(&pts[0], &tan[0], &probe).expect("frame"),
    );
    let mut spheres = Vec::new();
    for (p, f) in pts.iter().zip(&frames) {
        for d in [0.04, 0.09, 0.14] {
            spheres.push(Sphere {
                center: p + f.column(0) * d,
                radius: 0.085,
                stroke: 0,
            });
        }
    }
    let cfv_path = tmp("cfv.json");
    Cfv::from_spheres(spheres).save(&cfv_path).expect("save");
    let path = tmp("follow.csv");
    let sx = format!("{},{},{}", probe.x, probe.y, probe.z);
    // At the default 0.3 rad the apex of the A (a turn of a few millimetres' radius) is refused
    // as a flip of joint 6, at its place on the curve.
    let (code, rep, _) = rpar(&[
        "follow",
        "--curve",
        &s(&curve),
        "--cfv",
        &s(&cfv_path),
        "--start-x",
        &sx,
        "--out",
        &s(&path),
    ]);
    assert_eq!(code, 3);
    let f = &rep["first_failure_at_roll_0"];
    assert_eq!(f["reason"]["kind"], "branch_flip", "{rep}");
    let apex = truth.at(0.0) + Vector3::new(0.025, 0.1, 0.0);
    let at = Vector3::new(
        f["point"][0].as_f64().expect("x"),
        f["point"][1].as_f64().expect("y"),
        f["point"][2].as_f64().expect("z"),
    );
    assert!(
        (at - apex).norm() < 0.01,
        "the failure is at the apex of the A: {at:?}"
    );
    // Allowing the wrist to turn faster follows the whole curve.
    let (code, rep, err) = rpar(&[
        "follow",
        "--curve",
        &s(&curve),
        "--cfv",
        &s(&cfv_path),
        "--start-x",
        &sx,
        "--max-joint-step",
        "1.6",
        "--out",
        &s(&path),
    ]);
    assert_eq!(code, 0, "{err} {rep}");
    assert_eq!(rep["roll"], 0.0);
    let robot = RobotModel::load("puma560").expect("puma");
    let cfv = Cfv::load(&cfv_path).expect("load");
    let q_rows = read_rows(&path);
    assert_eq!(q_rows.len(), pts.len());
    let ee = &robot.end_effector;
    for (r, p) in q_rows.iter().zip(&pts) {
        let q = Joints::from_slice(&r[1..]);
        let tip = robot.end_effector_pose(&q) * Point3::new(0.0, 0.0, ee.length);
        assert!((tip.coords - p).norm() < 1e-6);
        assert!(
            cfv.contains_cylinder(
                &robot.end_effector_pose(&q),
                ee.radius,
                ee.length,
                &ContainSettings::default()
            )
            .inside
        );
    }
    // The probe tip on the tangent: no X axis; exit 2 with the reason.
    let on_axis = pts[0] + tan[0] * 0.05;
    let sx = format!("{},{},{}", on_axis.x, on_axis.y, on_axis.z);
    let (code, _, err) = rpar(&[
        "follow",
        "--curve",
        &s(&curve),
        "--cfv",
        &s(&cfv_path),
        "--start-x",
        &sx,
        "--out",
        &s(&tmp("never.csv")),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("tangent"), "{err}");
    // A CFV elsewhere: exit 3 naming the first failing sample.
    let far = tmp("far.json");
    Cfv::from_spheres(vec![Sphere {
        center: Vector3::new(-0.5, 0.5, 0.5),
        radius: 0.1,
        stroke: 0,
    }])
    .save(&far)
    .expect("save");
    let sx = format!("{},{},{}", probe.x, probe.y, probe.z);
    let (code, rep, _) = rpar(&[
        "follow",
        "--curve",
        &s(&curve),
        "--cfv",
        &s(&far),
        "--start-x",
        &sx,
        "--out",
        &s(&tmp("never.csv")),
    ]);
    assert_eq!(code, 3);
    assert_eq!(rep["status"], "no_roll");
    assert_eq!(rep["first_failure_at_roll_0"]["index"], 0);
    assert!(!tmp("never.csv").exists());
}

#[test]
fn bad_demo_files_name_the_line() {
    let demos = tmp("bad_demos.csv");
    std::fs::write(&demos, "demo,x,y,z\n1,0,0,0\n1.5,0,0,0\n").expect("write");
    let (code, _, err) = rpar(&[
        "learn",
        "--demos",
        demos.to_str().expect("utf8"),
        "--out",
        tmp("c.csv").to_str().expect("utf8"),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad_demos.csv:3") && err.contains("demo"),
        "{err}"
    );
    std::fs::write(&demos, "demo,x,y,z\n1,0,0,0\n1,0.1,0,0\n").expect("write");
    let (code, _, err) = rpar(&[
        "learn",
        "--demos",
        demos.to_str().expect("utf8"),
        "--out",
        tmp("c.csv").to_str().expect("utf8"),
    ]);
    assert_eq!(code, 3);
    assert!(err.contains("no usable demonstration"), "{err}");
}
