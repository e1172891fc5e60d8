//! The `rpar cfv` contract through the real binary: paint from a samples CSV, check the robot,
//! print stats; bad files exit 2 naming the file and line.

use std::path::PathBuf;

use rpar_core::{Joints, RobotModel};
use serde_json::Value;

use crate::common;

fn rpar(args: &[&str]) -> (i32, Value, String) {
    common::run_json(args)
}

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-cfv", name)
}

#[test]
fn paint_check_and_stats() {
    let robot = RobotModel::load("puma560").expect("puma");
    let q = robot.home;
    // Two strokes of probe samples along the end-effector axis and around it.
    let mut csv = String::from("stroke,x,y,z\n");
    let pose = robot.end_effector_pose(&q);
    for i in 0..40 {
        let z = -0.05 + 0.3 * i as f64 / 39.0;
        let p = pose * nalgebra::Point3::new(0.0, 0.0, z);
        csv.push_str(&format!("1,{},{},{}\n", p.x, p.y, p.z));
    }
    for i in 0..40 {
        let a = i as f64 / 40.0 * std::f64::consts::TAU;
        let p = pose * nalgebra::Point3::new(0.05 * a.cos(), 0.05 * a.sin(), 0.1);
        csv.push_str(&format!("2,{},{},{}\n", p.x, p.y, p.z));
    }
    let samples = tmp("samples.csv");
    std::fs::write(&samples, csv).expect("write");
    let out = tmp("cfv.json");
    let (code, painted, err) = rpar(&[
        "cfv",
        "paint",
        "--samples",
        samples.to_str().expect("utf8"),
        "--radius",
        "0.12",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(painted["samples"], 80);
    assert!((painted["r0"].as_f64().expect("r0") - 0.108).abs() < 1e-12);
    assert!(painted["spheres"].as_u64().expect("n") > 3);
    let qs = q
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let (code, check, err) = rpar(&[
        "cfv",
        "check",
        "--cfv",
        out.to_str().expect("utf8"),
        "--q",
        &qs,
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(check["inside"], true, "{check}");
    assert!(check["clearance"].as_f64().expect("clearance") >= 0.0);
    assert_eq!(check["cylinder"]["radius"], 0.04);
    let axis: Vec<f64> = check["cylinder"]["axis"]
        .as_array()
        .expect("axis")
        .iter()
        .map(|v| v.as_f64().expect("f"))
        .collect();
    assert!((axis.iter().map(|a| a * a).sum::<f64>() - 1.0).abs() < 1e-12);
    let far = Joints::from([1.5, 0.2, -0.5, 0.0, 0.3, 0.0]);
    let fs = far
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let (code, check, _) = rpar(&[
        "cfv",
        "check",
        "--cfv",
        out.to_str().expect("utf8"),
        "--q",
        &fs,
    ]);
    assert_eq!(code, 0);
    assert_eq!(check["inside"], false);
    assert!(check["clearance"].as_f64().expect("clearance") < 0.0);
    let (code, stats, err) = rpar(&["cfv", "stats", "--cfv", out.to_str().expect("utf8")]);
    assert_eq!(code, 0, "{err}");
    let v = &stats["union_volume"];
    assert!(v["lower"].as_f64().expect("lo") <= v["estimate"].as_f64().expect("est"));
    assert!(v["estimate"].as_f64().expect("est") <= v["upper"].as_f64().expect("hi"));
    assert!(stats["sphericity"].as_f64().expect("s") > 0.0);
}

#[test]
fn bad_samples_name_file_and_line() {
    let samples = tmp("bad.csv");
    std::fs::write(&samples, "stroke,x,y,z\n1,0,0,0\n1,0,zero,0\n").expect("write");
    let out = tmp("never.json");
    let (code, _, err) = rpar(&[
        "cfv",
        "paint",
        "--samples",
        samples.to_str().expect("utf8"),
        "--radius",
        "0.05",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.csv:3:") && err.contains("column y"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
    let (code, _, err) = rpar(&[
        "cfv",
        "paint",
        "--samples",
        samples.to_str().expect("utf8"),
        "--radius",
        "0.01",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("eq. (3)"), "{err}");
    let bad = tmp("bad.json");
    std::fs::write(
        &bad,
        "{\"version\": 1,\n\"spheres\": [ {\"center\": [1,2,3]} ]}",
    )
    .expect("write");
    let (code, _, err) = rpar(&["cfv", "stats", "--cfv", bad.to_str().expect("utf8")]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.json:2:") && err.contains("radius"),
        "{err}"
    );
}
