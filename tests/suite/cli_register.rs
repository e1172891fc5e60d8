//! `rpar register`: the mount of the real robot from pairs, from joints with `rpar track`'s
//! lines, and from touched points; refused inputs exit 3 and write nothing; `--write-scene`
//! gives a scene that `rpar run` plans on the registered robot.

use nalgebra::Vector3;
use rpar_core::pose::{distance, from_xyz_rpy, to_rows};
use rpar_core::register::synthetic_pairs;
use rpar_core::rng::SplitMix64;
use rpar_core::{Joints, Pose, RobotModel};
use serde_json::{Value, json};

use crate::common::{run, run_json, tmp};

/// The mount: 30 mm, −20 mm, 5 mm and 3° of yaw off B.
fn true_mount() -> Pose {
    from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 3f64.to_radians()])
}

fn marker() -> Pose {
    from_xyz_rpy([0.0, 0.03, 0.05], [0.0, 0.4, 1.2])
}

fn pose_of(rows: &Value) -> Pose {
    let m = nalgebra::Matrix4::from_fn(|r, c| rows[r][c].as_f64().expect("number"));
    let r = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Pose::from_parts(
        nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn assert_mount(got: &Pose, mm: f64, deg: f64) {
    let (dp, da) = distance(got, &true_mount());
    assert!(
        dp * 1e3 < mm && da.to_degrees() < deg,
        "mount off by {:.3} mm, {:.3}°",
        dp * 1e3,
        da.to_degrees()
    );
}

#[test]
fn pairs_give_the_mount_and_name_the_corrupted_pair() {
    let mut pairs = synthetic_pairs(&true_mount(), &marker(), 12, 0.5, 0.1, 5);
    pairs[3].observed = from_xyz_rpy([0.0, 0.03, 0.0], [0.05, 0.0, 0.0]) * pairs[3].observed;
    let file = json!({"pairs": pairs.iter().map(|p| json!({
        "robot": to_rows(&p.robot), "observed": to_rows(&p.observed)
    })).collect::<Vec<_>>()});
    let input = tmp("cli_register", "pairs.json");
    std::fs::write(&input, file.to_string()).expect("write");
    let out = tmp("cli_register", "reg.json");
    let (code, v, err) = run_json(&[
        "register",
        "--pairs",
        input.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    // x is base_T_O: the mount's inverse.
    assert_mount(&pose_of(&v["x"]).inverse(), 2.0, 0.2);
    let (dp, da) = distance(&pose_of(&v["y"]), &marker());
    assert!(dp < 2e-3 && da.to_degrees() < 0.2, "{dp} {da}");
    assert_eq!(v["outliers"], json!([3]));
    assert_eq!(v["per_pair"].as_array().map(Vec::len), Some(12));
    assert!(v["per_pair"][3]["mm"].as_f64().expect("mm") > 10.0);
    for key in ["rms_mm", "rms_deg", "sigma_mm", "sigma_deg", "margin_a_mm"] {
        assert!(
            v[key].as_f64().is_some_and(|x| x > 0.0 && x < 5.0),
            "{key}: {v}"
        );
    }
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("reg.json")).expect("json");
    assert_eq!(written, v);
}

#[test]
fn inputs_that_cannot_fix_the_mount_exit_3_and_write_nothing() {
    // Every pose turned about the same vertical axis.
    let pairs: Vec<Value> = (0..8)
        .map(|i| {
            let a = from_xyz_rpy(
                [0.4, 0.1 * f64::from(i) - 0.3, 0.3],
                [0.0, 0.0, 0.25 * f64::from(i)],
            );
            json!({"robot": to_rows(&a), "observed": to_rows(&(true_mount() * a * marker()))})
        })
        .collect();
    let input = tmp("cli_register", "one_axis.json");
    std::fs::write(&input, json!({"pairs": pairs}).to_string()).expect("write");
    let out = tmp("cli_register", "never.json");
    let (code, _, err) = run(&[
        "register",
        "--pairs",
        input.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("two independent axes"), "{err}");
    assert!(!out.exists());
    // Touch points on one line.
    let robot = RobotModel::load("puma560").expect("puma");
    let line: String = (0..4)
        .map(|i| {
            let q = robot.home;
            let mut base = robot.clone();
            base.mount = Pose::identity();
            let p = base.fk(&q).translation.vector + Vector3::new(0.0, 0.05 * f64::from(i), 0.0);
            let qs: Vec<String> = q.iter().map(|v| format!("{v}")).collect();
            format!("{},{},{},{}\n", qs.join(","), p.x, p.y, p.z)
        })
        .collect();
    let touch = tmp("cli_register", "line.csv");
    std::fs::write(&touch, line).expect("write");
    let (code, _, err) = run(&[
        "register",
        "--robot",
        "puma560",
        "--touch",
        touch.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("coincident") || err.contains("collinear"),
        "{err}"
    );
    assert!(!out.exists());
    // A rotation that is not one is bad input, named.
    let bad = json!({"pairs": [{"robot": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], "observed": to_rows(&Pose::identity())}]});
    std::fs::write(&input, bad.to_string()).expect("write");
    let (code, _, err) = run(&["register", "--pairs", input.to_str().expect("utf-8")]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("pairs[0].robot") && err.contains("orthonormal"),
        "{err}"
    );
}

/// Random PUMA joints around a pose in front of it, the wrist turned about all its axes.
fn poses(robot: &RobotModel, n: usize, seed: u64) -> Vec<Joints> {
    let mut rng = SplitMix64::new(seed);
    let centre = Joints::from_slice(&[0.0, -0.6, 0.3, 0.0, 0.6, 0.0]);
    (0..n)
        .map(|_| {
            let mut q = centre;
            for j in 0..6 {
                q[j] += rng.range(-0.5, 0.5);
            }
            assert!(robot.within_limits(&q, 0.0));
            q
        })
        .collect()
}

#[test]
fn touched_points_give_the_mount() {
    let robot = RobotModel::load("puma560").expect("puma");
    let mut base = robot.clone();
    base.mount = Pose::identity();
    let mut rng = SplitMix64::new(2);
    let rows: String = poses(&robot, 6, 3)
        .iter()
        .map(|q| {
            let tip = true_mount() * nalgebra::Point3::from(base.fk(q).translation.vector);
            let tip = tip.coords + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 2e-4;
            let qs: Vec<String> = q.iter().map(|v| format!("{v}")).collect();
            format!("{},{},{},{}\n", qs.join(","), tip.x, tip.y, tip.z)
        })
        .collect();
    let touch = tmp("cli_register", "touch.csv");
    std::fs::write(&touch, format!("q1,q2,q3,q4,q5,q6,x,y,z\n{rows}")).expect("write");
    let (code, v, err) = run_json(&[
        "register",
        "--robot",
        "puma560",
        "--touch",
        touch.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_mount(&pose_of(&v["x"]).inverse(), 2.0, 0.2);
    assert_eq!(v["per_point"].as_array().map(Vec::len), Some(6));
    assert!(v["rms_mm"].as_f64().expect("rms") < 1.0);
}

/// The form a user runs: the pendant's joints and `rpar track`'s lines, matched by frame; then
/// the scene written with the registered mount, which `rpar run` plans on, saying how far each
/// configuration moved.
#[test]
fn joints_and_track_lines_register_a_scene_that_runs_on_the_real_mount() {
    let robot = RobotModel::load("puma560").expect("puma");
    let mut flange = robot.clone();
    flange.mount = Pose::identity();
    flange.tool = Pose::identity();
    let mut rng = SplitMix64::new(8);
    let qs = poses(&robot, 12, 4);
    let mut track = String::new();
    let mut joints = String::from("frame,q1,q2,q3,q4,q5,q6\n");
    for (i, q) in qs.iter().enumerate() {
        let seen = true_mount() * flange.fk(q) * marker();
        let noisy = Pose::from_parts(
            nalgebra::Translation3::from(
                seen.translation.vector
                    + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 3e-4,
            ),
            seen.rotation,
        );
        let markers = if i == 5 {
            json!([{"id": 2, "base_T": to_rows(&Pose::identity())}])
        } else {
            json!([{"id": 7, "base_T": to_rows(&noisy)}])
        };
        track.push_str(&json!({"frame": format!("f{i}"), "markers": markers}).to_string());
        track.push('\n');
        let q: Vec<String> = q.iter().map(|v| format!("{v}")).collect();
        joints.push_str(&format!("{i},{}\n", q.join(",")));
    }
    let (tf, jf) = (
        tmp("cli_register", "poses.jsonl"),
        tmp("cli_register", "joints.csv"),
    );
    std::fs::write(&tf, track).expect("write");
    std::fs::write(&jf, joints).expect("write");
    let scene_out = tmp("cli_register", "registered.ron");
    let (code, v, err) = run_json(&[
        "register",
        "--robot",
        "puma560",
        "--joints",
        jf.to_str().expect("utf-8"),
        "--track",
        tf.to_str().expect("utf-8"),
        "--marker",
        "7",
        "--scene",
        "scenes/pick_place_full.ron",
        "--write-scene",
        scene_out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_mount(&pose_of(&v["x"]).inverse(), 2.0, 0.2);
    assert_eq!(v["samples"], 11);
    assert_eq!(v["skipped"][0]["frame"], 5, "{v}");
    // The scene: its mount is the registered one, and rpar run re-solves and plans there.
    let scene = rpar_scene::Scene::load(&scene_out).expect("the written scene loads");
    assert_mount(&scene.robot.mount, 2.0, 0.2);
    let reg = scene
        .file
        .registration
        .as_ref()
        .expect("registration recorded");
    assert_eq!((reg.from.as_str(), reg.samples), ("pairs", 11));
    let dir = tmp("cli_register", "run");
    let (code, _, err) = run(&[
        "run",
        scene_out.to_str().expect("utf-8"),
        "--out",
        dir.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("report"))
            .expect("json");
    let moved = &report["registration"]["configurations_moved_rad"][0];
    assert_eq!(moved["task"], "transfer");
    let moved: Vec<f64> = moved["moved_rad"]
        .as_array()
        .expect("moves")
        .iter()
        .map(|m| m.as_f64().expect("reachable before"))
        .collect();
    // 3° of yaw and 37 mm move every joint solution, by a few degrees, not by a branch change.
    assert!(moved.iter().all(|&m| m > 0.01 && m < 0.3), "{moved:?}");
    assert_eq!(
        report["tasks"][0]["status"], "found",
        "{}",
        report["tasks"][0]
    );
}

/// The pairs the window's registration tool saves (`q1..qn,x,y,z,qw,qx,qy,qz`, joints in rad and
/// the marker in B) register on the command line with `--robot`; a quaternion of zeros is named
/// by its line.
#[test]
fn a_pairs_csv_from_the_window_registers_with_the_robot() {
    let robot = RobotModel::load("puma560").expect("puma");
    let mut flange = robot.clone();
    flange.mount = Pose::identity();
    flange.tool = Pose::identity();
    let mut rows = String::from("q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz\n");
    for q in poses(&robot, 10, 8) {
        let observed = true_mount() * flange.fk(&q) * marker();
        let v = rpar_core::pose::to_xyz_wxyz(&observed);
        let cells: Vec<String> = q.iter().chain(v.iter()).map(|x| format!("{x}")).collect();
        rows.push_str(&cells.join(","));
        rows.push('\n');
    }
    let csv = tmp("cli_register", "window_pairs.csv");
    std::fs::write(&csv, &rows).expect("write");
    let (code, v, err) = run_json(&[
        "register",
        "--robot",
        "puma560",
        "--pairs",
        csv.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_mount(&pose_of(&v["x"]).inverse(), 0.01, 0.001);
    assert_eq!(v["per_pair"].as_array().map(Vec::len), Some(10));
    // The margin offered as eq. (3)'s `a`: the RMS plus three sigmas.
    let a = v["margin_a_mm"].as_f64().expect("a");
    let want = v["rms_mm"].as_f64().expect("rms") + 3.0 * v["sigma_mm"].as_f64().expect("σ");
    assert!((a - want).abs() < 1e-12, "{a} vs {want}");
    let lines: Vec<&str> = rows.lines().collect();
    let mut cells: Vec<&str> = lines[2].split(',').collect();
    for c in &mut cells[9..13] {
        *c = "0";
    }
    let broken = [lines[0], lines[1], &cells.join(",")].join("\n");
    std::fs::write(&csv, broken).expect("write");
    let (code, _, err) = run(&[
        "register",
        "--robot",
        "puma560",
        "--pairs",
        csv.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("window_pairs.csv:3: the quaternion qw,qx,qy,qz must not be zero"),
        "{err}"
    );
}
