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
    // The least manipulability along the path: Yoshikawa's measure at every sample of the
    // candidate's own timed path, worked out here from its CSV.
    let puma = rpar_core::RobotModel::load("puma560").expect("puma560");
    let csv = std::fs::read_to_string(out.join("puma560/path_transfer.csv")).expect("path");
    let least = csv
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            puma.manipulability(&rpar_core::Joints::from_slice(&v[1..]))
        })
        .fold(f64::INFINITY, f64::min);
    let m = row["min_manipulability"]
        .as_f64()
        .expect("min_manipulability");
    assert!(least.is_finite() && least > 0.0, "{least}");
    assert!(
        (m - least).abs() <= 1e-6 * least,
        "{m} against {least} from the path"
    );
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

/// The scene file of `scene` with `robot` standing at `mount` (none: the robot file's), its
/// task configurations written as the tool poses the scene's own robot reaches there, and no
/// expectations, session or registration: what a user would write to try that robot.
fn scene_with(
    scene: &rpar_scene::Scene,
    robot: &str,
    mount: Option<[f64; 3]>,
) -> rpar_scene::SceneFile {
    use rpar_scene::{ConfigSpec, PoseSpec};
    let mut file = scene.file.rebased(&scene.dir);
    file.robot.name = robot.into();
    file.robot.start_deg = None;
    if let Some(xyz) = mount {
        file.robot.mount = Some(PoseSpec {
            xyz,
            rpy_deg: [0.0, 0.0, 0.0],
        });
    }
    // A configuration given as joints of the scene's own robot becomes the tool pose it
    // reaches; one given as a pose stays as written.
    for (spec, qs) in file.tasks.iter_mut().zip(&scene.tasks) {
        for (c, q) in spec.configurations.iter_mut().zip(&qs.1) {
            if matches!(c, ConfigSpec::Joints(_)) {
                let p = PoseSpec::from_pose(&scene.robot.fk(q));
                *c = ConfigSpec::Pose {
                    xyz: p.xyz,
                    rpy_deg: p.rpy_deg,
                    branch: None,
                };
            }
        }
    }
    file.expect.clear();
    file.session = None;
    file.registration = None;
    file
}

fn write_scene(file: &rpar_scene::SceneFile, path: &std::path::Path) {
    std::fs::write(
        path,
        ron::ser::to_string_pretty(file, ron::ser::PrettyConfig::default()).expect("ron"),
    )
    .expect("write");
}

/// What `rpar run`'s report says of a run: legs found, cycle (tasks and followed curves),
/// effort, and each joint's peak gravity torque.
fn run_totals(r: &Value) -> (u64, f64, f64, Vec<f64>) {
    let (mut legs, mut cycle, mut effort) = (0, 0.0, 0.0);
    let mut peak: Vec<f64> = Vec::new();
    for t in r["tasks"].as_array().expect("tasks") {
        assert_eq!(t["status"], "found", "{t}");
        legs += t["legs"].as_array().expect("legs").len() as u64;
        cycle += t["duration_s"].as_f64().expect("duration");
        effort += t["effort"]["effort"].as_f64().expect("effort");
        for (j, p) in t["effort"]["peak_torque"]
            .as_array()
            .expect("peaks")
            .iter()
            .enumerate()
        {
            let p = p.as_f64().expect("peak").abs();
            if j >= peak.len() {
                peak.push(p);
            } else {
                peak[j] = peak[j].max(p);
            }
        }
    }
    // Curves the scene follows (a curve only learned has no `follow`).
    for c in r["curves"].as_array().expect("curves") {
        if let Some(d) = c.get("follow") {
            cycle += d["duration_s"]
                .as_f64()
                .expect("a followed curve's duration");
        }
    }
    (legs, cycle, effort, peak)
}

/// Each of four robots' rows (the PUMA, `UR5e` and Panda on Fig. 14, the IRB 120 on Fig. 15,
/// where each reaches) is what `rpar run` makes of a scene written here with that robot and
/// mount: the same legs, cycle, effort and peak torque against the robot's own limits.
#[test]
fn each_robot_s_row_is_rpar_run_of_a_scene_with_that_robot_and_mount() {
    for (scene_path, robots) in [
        (
            "scenes/pick_place_full.ron",
            &["puma560", "ur5e", "panda"][..],
        ),
        ("scenes/pick_place_miniature.ron", &["irb120"][..]),
    ] {
        let scene = rpar_scene::Scene::load(std::path::Path::new(scene_path)).expect("scene");
        let out = tmp("cli_compare", &format!("four_{}", robots[0]));
        let (code, v, err) = run_json(&[
            "compare",
            scene_path,
            "--robots",
            &robots.join(","),
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert_eq!(code, 0, "{err}");
        for (i, name) in robots.iter().enumerate() {
            let row = &v["robots"][i];
            assert_eq!(row["robot"], *name);
            assert_eq!(row["status"], "ok", "{row}");
            let own = tmp("cli_compare", &format!("own_{name}.ron"));
            write_scene(&scene_with(&scene, name, None), &own);
            let dir = tmp("cli_compare", &format!("own_{name}"));
            let (code, _, err) = run(&[
                "run",
                own.to_str().expect("utf-8"),
                "--out",
                dir.to_str().expect("utf-8"),
            ]);
            assert_eq!(code, 0, "{name}: {err}");
            let (legs, cycle, effort, peak) = run_totals(&report(&dir));
            assert!(legs > 0, "{name}");
            assert_eq!(row["legs_found"].as_u64(), Some(legs), "{name}");
            assert_eq!(row["legs"].as_u64(), Some(legs), "{name}");
            assert_eq!(row["cycle_s"].as_f64(), Some(cycle), "{name}");
            assert_eq!(row["effort"].as_f64(), Some(effort), "{name}");
            // The ratio against the limits the robot's own data gives (none for the PUMA and
            // the IRB 120, whose files give no torque limits).
            let limits = rpar_core::RobotModel::load(name)
                .expect("robot")
                .effort_limits();
            let ratio = peak
                .iter()
                .zip(&limits)
                .filter_map(|(p, l)| l.map(|l| p / l))
                .fold(None, |m: Option<f64>, r| Some(m.map_or(r, |m| m.max(r))));
            match (ratio, row["peak_torque_ratio"].as_f64()) {
                (Some(want), Some(got)) => assert!((got - want).abs() < 1e-12, "{name}"),
                (None, None) => assert!(limits.iter().all(Option::is_none), "{name}"),
                (want, got) => panic!("{name}: ratio {want:?} from the run, {got:?} in the row"),
            }
        }
    }
}

/// Every scene in `scenes/`, its robot bolted 2 m away: the placement search over two cells
/// (the scene's own mount and one 1.5 m away) finds the scene's own, writes `best.ron`, and
/// `rpar run` of it does every task and curve in exactly that cell's cycle.
#[test]
fn every_scene_moved_out_of_reach_is_placed_back_and_runs_in_its_cell_s_cycle() {
    let mut scenes: Vec<std::path::PathBuf> = std::fs::read_dir("scenes")
        .expect("scenes")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    scenes.sort();
    assert!(scenes.len() >= 9, "{scenes:?}");
    for path in scenes {
        let stem = path.file_stem().and_then(|s| s.to_str()).expect("name");
        let scene = rpar_scene::Scene::load(&path).expect("scene");
        let robot = scene.file.robot.name.clone();
        let moved = tmp("cli_compare", &format!("moved_{stem}.ron"));
        write_scene(&scene_with(&scene, &robot, Some([2.0, 0.0, 0.0])), &moved);
        let out = tmp("cli_compare", &format!("placed_{stem}"));
        let (code, v, err) = run_json(&[
            "compare",
            moved.to_str().expect("utf-8"),
            "--robots",
            &robot,
            "--place",
            "0,0,1.5,0,1.5,360",
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert_eq!(code, 0, "{stem}: {err}");
        assert_eq!(v["placements_tried"], 2, "{stem}");
        let best = &v["best"];
        assert_eq!(best["x"].as_f64(), Some(0.0), "{stem}: {best}");
        let far = &v["cells"][1];
        if !scene.tasks.is_empty() {
            assert!(far["why"].is_string(), "{stem}: the far cell fails: {far}");
        }
        let dir = tmp("cli_compare", &format!("placed_run_{stem}"));
        let (code, _, err) = run(&[
            "run",
            out.join("best.ron").to_str().expect("utf-8"),
            "--out",
            dir.to_str().expect("utf-8"),
        ]);
        assert_eq!(code, 0, "{stem}: {err}");
        let (_, cycle, _, _) = run_totals(&report(&dir));
        assert_eq!(best["cycle_s"].as_f64(), Some(cycle), "{stem}");
    }
}

/// The placement search does not plan a yaw whose cycle's lower bound is over a cycle already
/// found, and loses nothing by it: on two cells of Fig. 14, four yaws each, every placement
/// run on its own by `rpar run` (its mount written in the scene) gives the truth, and the
/// search's best placement, and each cell's best cycle, are exactly the truth's. The yaws it
/// pruned are ones that either have no path (searched to the limit, seconds each) or are
/// slower than the best.
#[test]
fn the_placement_search_prunes_only_placements_that_cannot_be_the_best() {
    let path = std::path::Path::new("scenes/pick_place_full.ron");
    let scene = rpar_scene::Scene::load(path).expect("Fig. 14");
    let z = scene.robot.mount.translation.vector.z;
    let out = tmp("cli_compare", "pruned_place");
    let (code, v, err) = run_json(&[
        "compare",
        path.to_str().expect("utf-8"),
        "--robots",
        "puma560",
        "--place",
        "-0.05,0.15,0.05,0.15,0.1,90",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["placements_tried"], 8);
    let pruned = v["placements_pruned"].as_u64().expect("pruned");
    assert!(pruned >= 1, "{v}");
    let best = v["best"]["cycle_s"].as_f64().expect("a best");
    let mut overall = f64::INFINITY;
    for (k, x) in [-0.05, 0.05].into_iter().enumerate() {
        let mut cell = f64::INFINITY;
        for yaw in [0.0, 90.0, 180.0, 270.0] {
            let mut file = scene_with(&scene, "puma560", Some([x, 0.15, z]));
            if let Some(m) = file.robot.mount.as_mut() {
                m.rpy_deg[2] = yaw;
            }
            let f = tmp("cli_compare", &format!("pruned_{k}_{yaw}.ron"));
            write_scene(&file, &f);
            let dir = tmp("cli_compare", &format!("pruned_run_{k}_{yaw}"));
            let (code, _, _) = run(&[
                "run",
                f.to_str().expect("utf-8"),
                "--out",
                dir.to_str().expect("utf-8"),
            ]);
            assert_eq!(code, 0, "rpar run of ({x}, 0.15) at {yaw}°");
            let r = report(&dir);
            let found = r["tasks"]
                .as_array()
                .is_some_and(|t| t.iter().all(|t| t["status"] == "found"));
            if found {
                cell = cell.min(run_totals(&r).1);
            }
        }
        let reported = v["cells"][k]["cycle_s"].as_f64().expect("a cycle");
        assert_eq!(reported, cell, "cell {k}: {}", v["cells"][k]);
        overall = overall.min(cell);
    }
    assert_eq!(best, overall);
}
