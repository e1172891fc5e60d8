//! `rpar compare`: a row agrees with `rpar run` of a scene that has that robot and mount; a
//! robot placed out of reach says which configuration and why; a robot that cannot be loaded is
//! a row with its error, not a crash; the table, chart and each candidate's run are written.

use serde_json::Value;

use crate::common::{run, run_json, tmp};

fn report(dir: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("report"))
        .expect("json")
}

#[test]
fn a_row_agrees_with_rpar_run_and_an_out_of_reach_robot_names_its_configuration() {
    let out = tmp("cli_compare", "fig14");
    let (code, v, err) = run_json(&[
        "compare",
        "scenes/pick_place_full.ron",
        "--robots",
        "puma560,no_such_robot",
        "--out",
        out.to_str().expect("utf-8"),
        "--jobs",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["best"], "puma560");
    let rows = v["robots"].as_array().expect("rows");
    assert_eq!(rows[1]["status"], "error", "{}", rows[1]);
    assert!(
        rows[1]["error"]
            .as_str()
            .is_some_and(|e| e.contains("no_such_robot"))
    );
    // The scene's own robot at its own mount: the same numbers as `rpar run` of the scene.
    let own = tmp("cli_compare", "fig14_run");
    let (code, _, err) = run(&[
        "run",
        "scenes/pick_place_full.ron",
        "--out",
        own.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    let r = report(&own);
    let task = &r["tasks"][0];
    let row = &rows[0];
    assert_eq!(row["status"], "ok");
    assert_eq!(
        (row["legs_found"].as_u64(), row["legs"].as_u64()),
        (Some(1), Some(1))
    );
    let close =
        |a: &Value, b: &Value| (a.as_f64().expect("a") - b.as_f64().expect("b")).abs() < 1e-9;
    assert!(
        close(&row["cycle_s"], &task["duration_s"]),
        "{} vs {}",
        row["cycle_s"],
        task["duration_s"]
    );
    assert!(close(&row["effort"], &task["effort"]["effort"]));
    assert!(close(&row["joint_path_rad"], &task["joint_path_length"]));
    assert!(row["min_manipulability"].as_f64().is_some_and(|m| m > 0.0));
    for f in [
        "compare.json",
        "compare.md",
        "compare.png",
        "puma560/report.json",
        "puma560/path_transfer.csv",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(out.join("compare.md")).expect("md");
    assert!(md.contains("| puma560 | ok | 1/1 |"), "{md}");
    // Bolted 2 m away, nothing is reached: named, with the reason, and exit 3.
    let far = tmp("cli_compare", "far");
    let (code, v, err) = run_json(&[
        "compare",
        "scenes/pick_place_full.ron",
        "--robots",
        "puma560",
        "--mount",
        "2.0,0,0,0",
        "--out",
        far.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(v["best"].is_null());
    let row = &v["robots"][0];
    assert_eq!(row["status"], "unreachable");
    assert_eq!(
        row["configurations_reachable"],
        serde_json::json!([false, false])
    );
    let first = &row["unreachable"][0];
    assert_eq!(
        (first["task"].as_str(), first["configuration"].as_u64()),
        (Some("transfer"), Some(0))
    );
    assert!(
        first["why"]
            .as_str()
            .is_some_and(|w| w.starts_with("out of reach")),
        "{first}"
    );
}

/// The placement search: on Fig. 14 with the PUMA bolted 0.4 m behind where it can work, the
/// search over the bench finds a placement where the task plans, writes it as a scene that
/// `rpar run` plans, and names why the others fail.
#[test]
fn the_placement_search_finds_where_a_badly_placed_robot_can_work() {
    let scene = rpar_scene::Scene::load(std::path::Path::new("scenes/pick_place_full.ron"))
        .expect("Fig. 14");
    let mut file = scene.file.rebased(&scene.dir);
    file.robot.mount = Some(rpar_scene::PoseSpec {
        xyz: [-0.4, 0.0, 0.0],
        rpy_deg: [0.0, 0.0, 0.0],
    });
    let bad = tmp("cli_compare", "badly_placed.ron");
    std::fs::write(
        &bad,
        ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default()).expect("ron"),
    )
    .expect("write");
    let as_given = tmp("cli_compare", "as_given");
    let (code, _, _) = run(&[
        "run",
        bad.to_str().expect("utf-8"),
        "--out",
        as_given.to_str().expect("utf-8"),
    ]);
    assert_ne!(code, 0, "the given mount cannot do the task");
    let out = tmp("cli_compare", "place");
    let (code, v, err) = run_json(&[
        "compare",
        bad.to_str().expect("utf-8"),
        "--robots",
        "puma560",
        "--place",
        // One row of three cells (x = -0.4, -0.2, 0.0 at y = -0.1), two yaws each.
        "-0.4,-0.1,0.0,-0.1,0.2,180",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["placements_tried"], 6);
    let best = &v["best"];
    assert!(best["x"].as_f64().is_some_and(|x| x > -0.3), "{best}");
    let cells = v["cells"].as_array().expect("cells");
    let behind = cells
        .iter()
        .find(|c| c["x"].as_f64() == Some(-0.4))
        .expect("a cell at x = -0.4");
    assert!(behind["cycle_s"].is_null());
    assert!(
        behind["why"]
            .as_str()
            .is_some_and(|w| w.contains("out of reach")),
        "{behind}"
    );
    for f in ["placement.json", "placement.png", "best.ron"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let run_best = tmp("cli_compare", "best_run");
    let (code, _, err) = run(&[
        "run",
        out.join("best.ron").to_str().expect("utf-8"),
        "--out",
        run_best.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    let r = report(&run_best);
    assert_eq!(r["tasks"][0]["status"], "found");
    let cycle = r["tasks"][0]["duration_s"].as_f64().expect("duration");
    assert!(
        (cycle - best["cycle_s"].as_f64().expect("cycle")).abs() < 1e-9,
        "{cycle} vs {best}"
    );
}

/// The peak gravity torque against the joints' torque limits: for the `UR5e`, whose URDF gives
/// `<limit effort>` for every joint, the ratio is the largest peak over its joint's limit (read
/// here from the file itself); a built-in DH robot without published limits has none.
#[test]
fn the_peak_torque_is_compared_with_the_urdf_s_limits() {
    let urdf = std::fs::read_to_string("assets/robots/ur5e/ur5e.urdf").expect("urdf");
    let limits: Vec<f64> = urdf
        .split("effort=\"")
        .skip(1)
        .map(|rest| {
            rest.split('"')
                .next()
                .and_then(|v| v.parse().ok())
                .expect("a number")
        })
        .collect();
    assert_eq!(limits, vec![150.0, 150.0, 150.0, 28.0, 28.0, 28.0]);
    let out = tmp("cli_compare", "ur5e_torque");
    let (code, v, err) = run_json(&[
        "compare",
        "scenes/pick_place_ur5e.ron",
        "--robots",
        "ur5e,puma560",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(code == 0 || code == 3, "{err}");
    let ur = &v["robots"][0];
    assert_eq!(ur["status"], "ok", "{ur}");
    let peak: Vec<f64> = ur["peak_torque_nm"]
        .as_array()
        .expect("peaks")
        .iter()
        .map(|p| p.as_f64().expect("peak"))
        .collect();
    let (want, joint) = peak
        .iter()
        .zip(&limits)
        .enumerate()
        .map(|(i, (p, l))| (p / l, i + 1))
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
    assert!(want > 0.0 && want < 1.0, "{want}");
    let got = ur["peak_torque_ratio"].as_f64().expect("a ratio");
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    assert_eq!(ur["peak_torque_joint"].as_u64(), Some(joint as u64));
    let puma = &v["robots"][1];
    assert!(puma["peak_torque_ratio"].is_null(), "{puma}");
    assert!(
        puma["torque_limits_nm"]
            .as_array()
            .is_some_and(|l| l.len() == 6 && l.iter().all(Value::is_null))
    );
    let md = std::fs::read_to_string(out.join("compare.md")).expect("md");
    assert!(
        md.contains(&format!("{:.0} % (joint {joint})", want * 100.0)),
        "{md}"
    );
}
