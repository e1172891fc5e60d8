//! Real photographs and real calibration files through the `rpar` binary: OpenCV's own
//! tutorial photograph of six printed markers with the calibration file OpenCV ships for it
//! (no image size), every id of the dictionary tracked and the ones outside a map reported, and
//! a calibration whose board is given the wrong way round refused with the cause.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde_json::Value;

use crate::common;

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-real", name)
}

fn s(p: &Path) -> String {
    p.to_str().expect("utf8").to_string()
}

fn data(rel: &str) -> String {
    format!("{}/tests/data/opencv/{rel}", env!("CARGO_MANIFEST_DIR"))
}

/// A folder holding just the photograph.
fn photo_folder() -> PathBuf {
    let dir = tmp("photo");
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::copy(
        data("singlemarkersoriginal.jpg"),
        dir.join("singlemarkersoriginal.jpg"),
    )
    .expect("copy");
    dir
}

/// The photograph's marker corners (px, OpenCV order), checked by eye on 10× crops: each sits
/// on the outer corner of the printed black square. An eye on a crop puts the edge halfway in
/// grey, which on an sRGB-encoded photo is on the ink's side of halfway in light, where rpar
/// puts it: on the ChArUco photo, whose truth is the chessboard's geometry, that is 0.5 px (see
/// the tracking crate's `on_the_real_charuco_photo_the_corners_are_where_the_ink_is`). So the
/// corners are held to 1.25 px of these picks.
const CORNERS: [(u32, [[f64; 2]; 4]); 6] = [
    (
        23,
        [
            [298.0, 185.0],
            [334.2, 185.9],
            [334.9, 211.9],
            [296.9, 211.3],
        ],
    ),
    (
        40,
        [
            [359.0, 309.4],
            [404.4, 309.8],
            [409.7, 350.7],
            [361.7, 350.4],
        ],
    ),
    (
        62,
        [
            [233.0, 273.1],
            [189.6, 273.0],
            [196.1, 240.4],
            [237.3, 241.0],
        ],
    ),
    (
        98,
        [
            [427.0, 255.0],
            [468.4, 255.7],
            [477.4, 289.1],
            [433.7, 288.4],
        ],
    ),
    (
        124,
        [
            [425.0, 162.7],
            [430.3, 186.3],
            [393.9, 186.0],
            [390.0, 162.1],
        ],
    ),
    (
        203,
        [
            [195.1, 154.6],
            [230.4, 155.3],
            [226.7, 178.5],
            [189.6, 178.1],
        ],
    ),
];

fn markers(out: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(out).expect("poses");
    let line: Value = serde_json::from_str(text.lines().next().expect("one frame")).expect("json");
    line["markers"].as_array().expect("markers").clone()
}

#[test]
fn the_tutorial_photo_tracks_all_six_markers_with_opencvs_own_calibration_file() {
    let out = tmp("photo.jsonl");
    let (code, _, err) = common::run(&[
        "track",
        "--images",
        &s(&photo_folder()),
        "--calib",
        &data("tutorial_camera_params.yml"),
        "--dict",
        "DICT_6X6_250",
        "--size",
        "0.05",
        "--out",
        &s(&out),
    ]);
    // The file has no image size: it is taken from the frames, and the user is told.
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("gives no image size; using the frames' 640×480"),
        "{err}"
    );
    let found = markers(&out);
    let ids: Vec<u64> = found
        .iter()
        .map(|m| m["id"].as_u64().expect("id"))
        .collect();
    assert_eq!(ids, [23, 40, 62, 98, 124, 203], "every marker of the photo");
    for (id, want) in CORNERS {
        let m = found.iter().find(|m| m["id"] == id).expect("found");
        assert_eq!(m["in_map"], true);
        for (k, w) in want.iter().enumerate() {
            let c = &m["corners"][k];
            let (x, y) = (c[0].as_f64().expect("x"), c[1].as_f64().expect("y"));
            let d = ((x - w[0]).powi(2) + (y - w[1]).powi(2)).sqrt();
            assert!(
                d < 1.25,
                "marker {id} corner {k}: ({x}, {y}) is {d} px from {w:?}"
            );
        }
        assert!(m["reproj_px"].as_f64().expect("rms") < 0.5);
    }
    // The markers are printed on one sheet: their centres lie in one plane (within 6 % of the
    // sheet's extent, whatever the assumed marker size) and each marker's face looks along
    // that plane's normal (within 15°, what a 40 px marker's single-view pose gives).
    let at = |m: &Value, key: &str| Vector3::from_fn(|i, _| m[key][i].as_f64().expect("number"));
    let centres: Vec<Vector3<f64>> = found.iter().map(|m| at(m, "tvec")).collect();
    let mean = centres.iter().sum::<Vector3<f64>>() / centres.len() as f64;
    let scatter = centres
        .iter()
        .map(|c| (c - mean) * (c - mean).transpose())
        .sum::<Matrix3<f64>>();
    let eig = scatter.symmetric_eigen();
    let (imin, imax) = (eig.eigenvalues.imin(), eig.eigenvalues.imax());
    let normal = eig.eigenvectors.column(imin).into_owned();
    let extent = eig.eigenvalues[imax].sqrt();
    for (m, c) in found.iter().zip(&centres) {
        let off = (c - mean).dot(&normal).abs();
        assert!(
            off < 0.06 * extent,
            "marker {} is {off} m off the sheet",
            m["id"]
        );
        let face = UnitQuaternion::from_scaled_axis(at(m, "rvec")) * Vector3::z();
        let angle = face.dot(&normal).abs().min(1.0).acos().to_degrees();
        assert!(
            angle < 15.0,
            "marker {} faces {angle}° off the sheet",
            m["id"]
        );
    }
}

#[test]
fn markers_outside_the_map_are_reported_not_dropped() {
    let map = tmp("two.ron");
    std::fs::write(
        &map,
        r#"(dictionary: "DICT_6X6_250", markers: [(id: 23, role: base, size: 0.05), (id: 40, role: other, size: 0.05)])"#,
    )
    .expect("map");
    let out = tmp("mapped.jsonl");
    let (code, _, err) = common::run(&[
        "track",
        "--images",
        &s(&photo_folder()),
        "--calib",
        &data("tutorial_camera_params.yml"),
        "--markers",
        &s(&map),
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("4 marker(s) seen that are not in the marker map")
            && ["62", "98", "124", "203"]
                .iter()
                .all(|id| err.contains(&format!("id {id} in 1 frame(s)"))),
        "{err}"
    );
    let found = markers(&out);
    let in_map = |v: bool| -> Vec<u64> {
        found
            .iter()
            .filter(|m| m["in_map"] == v)
            .map(|m| m["id"].as_u64().expect("id"))
            .collect()
    };
    assert_eq!(in_map(true), [23, 40]);
    assert_eq!(in_map(false), [62, 98, 124, 203]);
}

#[test]
fn a_board_given_the_wrong_way_round_is_refused_with_the_cause_and_nothing_written() {
    // Synthetic views of a 5×7 ChArUco board (the real-photo case: a user typed 7x5).
    let mut keys = String::new();
    for i in 0..8 {
        let a = i as f64 * std::f64::consts::TAU / 8.0;
        keys.push_str(&format!(
            "(t: {}, xyz: ({}, {}, {}), rpy_deg: ({}, {}, {})),",
            i as f64,
            0.08 * a.sin(),
            0.06 * a.cos(),
            0.6,
            180.0 + 25.0 * a.cos(),
            25.0 * a.sin(),
            6.0 * a.sin()
        ));
    }
    let scene = format!(
        "(width: 640, height: 480, fx: 610.0, fy: 605.0, cx: 322.0, cy: 236.0, fps: 1.0, frames: 8, dictionary: \"DICT_4X4_50\", noise: 1.0, blur: 0.5, markers: [], charuco: Some((squares_x: 5, squares_y: 7, square: 0.04, marker: 0.03, keyframes: [{keys}])))"
    );
    let sp = tmp("board57.ron");
    std::fs::write(&sp, scene).expect("write");
    let dir = tmp("board57_frames");
    let (code, _, err) = common::run(&["synth", &s(&sp), "--out", &s(&dir)]);
    assert_eq!(code, 0, "{err}");
    for f in ["truth.jsonl", "camera.yaml"] {
        std::fs::remove_file(dir.join(f)).expect("rm");
    }
    let calibrate = |squares: &str, out: &Path| {
        common::run(&[
            "calibrate",
            "--images",
            &s(&dir),
            "--squares",
            squares,
            "--square",
            "0.04",
            "--marker",
            "0.03",
            "--out",
            &s(out),
        ])
    };
    let wrong = tmp("wrong.yaml");
    let _ = std::fs::remove_file(&wrong);
    let (code, _, err) = calibrate("7x5", &wrong);
    assert_eq!(code, 3, "refused as a fit without a solution: {err}");
    assert!(
        err.contains("cannot be right") && err.contains("--squares 5x7 fits"),
        "{err}"
    );
    assert!(!wrong.exists(), "nothing written");
    let right = tmp("right.yaml");
    let (code, o, err) = calibrate("5x7", &right);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(o.trim()).expect("json");
    assert!(v["rms_px"].as_f64().expect("rms") < 1.0, "{v}");
    assert_eq!(
        v["views"].as_array().expect("views").len() as u64,
        v["used"].as_u64().expect("used")
    );
    let fx = v["fx"].as_f64().expect("fx");
    assert!((fx - 610.0).abs() < 0.01 * 610.0, "fx {fx}");
}

#[test]
fn real_chessboard_photos_calibrate_as_a_second_tool_does() {
    let out = tmp("left.yaml");
    let (code, o, err) = common::run(&[
        "calibrate",
        "--images",
        &data("left"),
        "--pattern",
        "chessboard",
        "--squares",
        "10x7",
        "--square",
        "0.025",
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(o.trim()).expect("json");
    // OpenCV 5.1's result on the same nine photographs (tests/data/opencv/README.md).
    let reference = [
        ("fx", 537.885),
        ("fy", 538.116),
        ("cx", 340.135),
        ("cy", 236.947),
    ];
    for (key, want) in reference {
        let got = v[key].as_f64().expect(key);
        let tol = if key.starts_with('f') {
            0.01 * want
        } else {
            3.0
        };
        assert!(
            (got - want).abs() < tol,
            "{key} {got} px, the second tool has {want} px"
        );
    }
    assert!(v["rms_px"].as_f64().expect("rms") < 0.5, "{v}");
    // A view far off the others is dropped and named, on stderr and in the report.
    for d in v["dropped"].as_array().expect("dropped") {
        let name = d["image"].as_str().expect("name");
        assert!(err.contains(&format!("dropped {name}")), "{err}");
    }
    assert!(v["used"].as_u64().expect("used") >= 8);
    let c = rpar_tracking::Calibration::load(&out).expect("written");
    assert_eq!((c.width, c.height), (640, 480));
}
