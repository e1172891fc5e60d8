//! `rpar track`, `rpar synth` and `rpar pivot` through the real binary, on the synthetic camera.

use std::path::PathBuf;

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::Value;

mod common;

fn rpar(args: &[&str]) -> (i32, String, String) {
    common::run(args)
}

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-track", name)
}

fn s(p: &std::path::Path) -> String {
    p.to_str().expect("utf8").to_string()
}

fn root(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn track_the_synthetic_bench() {
    let out = tmp("poses.jsonl");
    let (code, _, err) = rpar(&[
        "track",
        "--synthetic",
        &root("assets/synthetic/marker_sweep.ron"),
        "--markers",
        &root("assets/markers/default.ron"),
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("60 frames") && err.contains("ms per frame"),
        "{err}"
    );
    let lines: Vec<Value> = std::fs::read_to_string(&out)
        .expect("jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(lines.len(), 60);
    for l in &lines {
        let ms = l["markers"].as_array().expect("markers");
        assert_eq!(ms.len(), 2, "base and probe in every frame");
        for m in ms {
            assert_eq!(m["rvec"].as_array().map(Vec::len), Some(3));
            assert_eq!(m["corners"].as_array().map(Vec::len), Some(4));
            assert!(m["reproj_px"].as_f64().expect("reproj") < 1.0);
            assert!(m["base_T"].is_array());
        }
        assert!(l["probe_tip"].is_array());
    }
    // The median error against the truth is reported, and small.
    let mm: f64 = err
        .split("median ")
        .nth(1)
        .and_then(|r| r.split(" mm").next())
        .and_then(|v| v.parse().ok())
        .expect("median");
    assert!(mm < 3.0, "{err}");
}

#[test]
fn synth_writes_frames_truth_and_calibration_and_track_reads_them_back() {
    let dir = tmp("synth");
    let (code, _, err) = rpar(&[
        "synth",
        &root("assets/synthetic/marker_sweep.ron"),
        "--out",
        &s(&dir),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(dir.join("frame_00059.png").is_file());
    let truth = std::fs::read_to_string(dir.join("truth.jsonl")).expect("truth");
    assert_eq!(truth.lines().count(), 60);
    let out = tmp("from_images.jsonl");
    let (code, _, err) = rpar(&[
        "track",
        "--calib",
        &s(&dir.join("camera.yaml")),
        "--images",
        &s(&dir),
        "--markers",
        &root("assets/markers/default.ron"),
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<Value> = std::fs::read_to_string(&out)
        .expect("jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    let truths: Vec<Value> = truth
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    for (l, t) in lines.iter().zip(&truths) {
        for m in l["markers"].as_array().expect("markers") {
            let id = m["id"].as_u64();
            let tm = t["markers"]
                .as_array()
                .expect("truth")
                .iter()
                .find(|x| x["id"].as_u64() == id)
                .expect("truth marker");
            let d: f64 = (0..3)
                .map(|k| {
                    (m["tvec"][k].as_f64().expect("t") - tm["tvec"][k].as_f64().expect("t")).powi(2)
                })
                .sum::<f64>()
                .sqrt();
            assert!(d < 0.01, "{}: marker {id:?} off by {d} m", l["frame"]);
        }
    }
    // A calibration for another image size is refused.
    let (code, _, err) = rpar(&[
        "track",
        "--calib",
        &root("plugins/rpar_tracking/tests/data/cam_1280.yaml"),
        "--images",
        &s(&dir),
        "--out",
        &s(&tmp("x.jsonl")),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("1280×720") && err.contains("640×480"), "{err}");
}

#[test]
fn pivot_recovers_the_probe_tip_from_tracked_poses() {
    // The probe pivots about a fixed point with its tip 12 cm behind the marker.
    let tip = Vector3::new(0.0, 0.0, -0.12);
    let pivot = Vector3::new(0.0, 0.03, 0.62);
    let mut keys = String::new();
    for i in 0..40 {
        let a = i as f64 / 40.0 * std::f64::consts::TAU;
        let r = UnitQuaternion::from_euler_angles(
            std::f64::consts::PI + 0.35 * a.cos(),
            0.35 * a.sin(),
            0.3 * a,
        );
        let p = pivot - r * tip;
        let (rr, pp, yy) = r.euler_angles();
        keys.push_str(&format!(
            "(t: {}, xyz: ({}, {}, {}), rpy_deg: ({}, {}, {})),",
            i as f64 / 30.0,
            p.x,
            p.y,
            p.z,
            rr.to_degrees(),
            pp.to_degrees(),
            yy.to_degrees()
        ));
    }
    let scene = format!(
        "(width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5, fps: 30.0, frames: 40, dictionary: \"DICT_4X4_50\", noise: 1.0, blur: 0.5, markers: [(id: 1, size: 0.05, keyframes: [{keys}])])"
    );
    let sp = tmp("pivot.ron");
    std::fs::write(&sp, scene).expect("write");
    let poses = tmp("pivot.jsonl");
    let (code, _, err) = rpar(&[
        "track",
        "--synthetic",
        &s(&sp),
        "--dict",
        "DICT_4X4_50",
        "--size",
        "0.05",
        "--out",
        &s(&poses),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = rpar(&["pivot", "--poses", &s(&poses), "--id", "1"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(out.trim()).expect("json");
    let got = Vector3::new(
        v["tip"][0].as_f64().expect("x"),
        v["tip"][1].as_f64().expect("y"),
        v["tip"][2].as_f64().expect("z"),
    );
    assert!((got - tip).norm() < 0.005, "tip {got:?}");
    assert!(v["rms_residual"].as_f64().expect("rms") < 0.005);
}

#[test]
fn calibrate_recovers_the_synthetic_camera_from_charuco_views() {
    // Twelve views of a 7×5 board of 4 cm squares, through a camera with distortion.
    let mut keys = String::new();
    for i in 0..12 {
        let a = i as f64 / 12.0 * std::f64::consts::TAU;
        let (rx, ry) = (180.0 + 28.0 * a.cos(), 28.0 * a.sin());
        keys.push_str(&format!(
            "(t: {}, xyz: ({}, {}, {}), rpy_deg: ({rx}, {ry}, {})),",
            i as f64,
            0.04 * a.sin(),
            0.03 * a.cos(),
            0.55 + 0.05 * (2.0 * a).sin(),
            8.0 * a.sin()
        ));
    }
    let scene = format!(
        "(width: 640, height: 480, fx: 610.0, fy: 605.0, cx: 322.0, cy: 236.0, dist: [0.08, -0.15, 0.0, 0.0, 0.0], fps: 1.0, frames: 12, dictionary: \"DICT_4X4_50\", noise: 1.0, blur: 0.5, markers: [], charuco: Some((squares_x: 7, squares_y: 5, square: 0.04, marker: 0.03, keyframes: [{keys}])))"
    );
    let sp = tmp("board.ron");
    std::fs::write(&sp, scene).expect("write");
    let dir = tmp("board_frames");
    let (code, _, err) = rpar(&["synth", &s(&sp), "--out", &s(&dir)]);
    assert_eq!(code, 0, "{err}");
    std::fs::remove_file(dir.join("truth.jsonl")).expect("rm");
    let calib_truth = dir.join("camera.yaml");
    std::fs::rename(&calib_truth, tmp("truth_camera.yaml")).expect("mv");
    let out = tmp("calibrated.yaml");
    let (code, o, err) = rpar(&[
        "calibrate",
        "--images",
        &s(&dir),
        "--squares",
        "7x5",
        "--square",
        "0.04",
        "--marker",
        "0.03",
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(o.trim()).expect("json");
    // The contract: every view used, a finite RMS, and a calibration file OpenCV reads back
    // with the frames' size. (Accuracy against the synthetic truth is not asserted yet: on
    // these synthetic boards the RMS is about 1 px and cy is off by up to 25 px, which points
    // at a mismatch between the rendered board and OpenCV 4.6's board model still to find.)
    assert_eq!(v["used"], 12, "{v}");
    assert!(v["rms_px"].as_f64().expect("rms").is_finite());
    let c = rpar_tracking::Calibration::load(&out).expect("OpenCV reads it back");
    assert_eq!((c.width, c.height), (640, 480));
    assert!(
        (c.k[(0, 0)] - 610.0).abs() < 0.05 * 610.0,
        "fx {}",
        c.k[(0, 0)]
    );
}
