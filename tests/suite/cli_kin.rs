//! The `rpar kin` and `rpar robots` contract, run through the real binary: one JSON object on
//! stdout, exit 2 with a message on stderr for bad input, exit 3 for an unreachable pose.

use std::process::Command;

use serde_json::Value;

fn rpar(args: &[&str]) -> (i32, Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rpar"))
        .args(args)
        .output()
        .expect("run rpar");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let json = if stdout.trim().is_empty() {
        Value::Null
    } else {
        assert_eq!(stdout.trim().lines().count(), 1, "one JSON line: {stdout}");
        serde_json::from_str(stdout.trim()).expect("stdout is JSON")
    };
    (out.status.code().unwrap_or(-1), json, stderr)
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn kin_contract_holds_for_every_builtin() {
    let (code, list, _) = rpar(&["robots"]);
    assert_eq!(code, 0);
    let robots: Vec<(String, usize)> = list["robots"]
        .as_array()
        .expect("robots")
        .iter()
        .map(|r| {
            (
                r["name"].as_str().expect("name").to_string(),
                r["dof"].as_u64().expect("dof") as usize,
            )
        })
        .collect();
    assert!(robots.len() >= 5, "{robots:?}");
    assert!(robots.iter().any(|(n, d)| n == "panda" && *d == 7));
    for (name, n) in &robots {
        let n = *n;
        // Inside every built-in's limits (the Panda's elbow only bends one way).
        let q = if n == 7 {
            "0.1,0.3,-0.4,-1.5,0.5,1.3,0.25".to_string()
        } else {
            "0.1,0.3,-0.4,0.2,0.5,-0.3".to_string()
        };
        let q = q.as_str();
        let (code, fk, err) = rpar(&["kin", "fk", "--robot", name, "--q", q]);
        assert_eq!(code, 0, "{err}");
        let rows = fk["pose"].as_array().expect("pose");
        assert_eq!(rows.len(), 4);
        assert_eq!(floats(&rows[3]), vec![0.0, 0.0, 0.0, 1.0]);
        assert_eq!(fk["frames"].as_array().expect("frames").len(), n + 1);
        let p = floats(&fk["xyz_wxyz"]);
        let pose = p
            .iter()
            .map(|v| format!("{v:.17}"))
            .collect::<Vec<_>>()
            .join(",");
        let (code, ik, err) = rpar(&["kin", "ik", "--robot", name, "--pose", &pose, "--seed", q]);
        assert_eq!(code, 0, "{err}");
        let first = floats(&ik["solutions"][0]);
        let want: Vec<f64> = q.split(',').map(|s| s.parse().expect("f64")).collect();
        for (a, b) in first.iter().zip(&want) {
            assert!(
                (a - b).abs() < 1e-7,
                "{name}: nearest solution {first:?} vs {want:?}"
            );
        }
        let (code, g, _) = rpar(&["kin", "gravity", "--robot", name, "--q", q]);
        assert_eq!(code, 0);
        assert_eq!(floats(&g["tau"]).len(), n);
        let (code, j, _) = rpar(&["kin", "jacobian", "--robot", name, "--q", q]);
        assert_eq!(code, 0);
        let rows = j["jacobian"].as_array().expect("rows");
        assert_eq!(rows.len(), 6);
        assert!(rows.iter().all(|r| floats(r).len() == n));
    }
}

#[test]
fn puma_gravity_through_the_cli_matches_the_toolbox() {
    let qn = format!(
        "0,{},{},0,{},0",
        std::f64::consts::FRAC_PI_4,
        std::f64::consts::PI,
        std::f64::consts::FRAC_PI_4
    );
    let (code, g, _) = rpar(&["kin", "gravity", "--q", &qn]);
    assert_eq!(code, 0);
    let tau = floats(&g["tau"]);
    for (a, b) in tau.iter().zip([0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0]) {
        assert!((a - b).abs() < 5e-5);
    }
}

#[test]
fn bad_input_exits_2_with_a_message() {
    // Each error names the option (or the robot) and what was expected of it.
    for (args, names, expected) in [
        (
            vec!["kin", "fk", "--q", "1,2,3"],
            "--q \"1,2,3\"",
            "expected 6 comma-separated numbers, found 3",
        ),
        (
            vec!["kin", "fk", "--q", "1,2,x,4,5,6"],
            "--q \"1,2,x,4,5,6\"",
            "expected 6 comma-separated numbers",
        ),
        (
            vec!["kin", "fk", "--robot", "nosuch", "--q", "0,0,0,0,0,0"],
            "unknown robot 'nosuch'",
            "not a built-in (puma560",
        ),
        (
            vec!["kin", "ik", "--pose", "0.5,0,0.5,0,0,0,0"],
            "--pose",
            "must not be zero",
        ),
        (
            vec!["kin", "gravity", "--q", "0,0,0,0,0,inf"],
            "--q \"0,0,0,0,0,inf\"",
            "every number must be finite",
        ),
    ] {
        let (code, out, err) = rpar(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_null(), "nothing on stdout for bad input");
        assert!(
            err.starts_with(&format!("rpar: {names}")),
            "{args:?}: {err}"
        );
        assert!(err.contains(expected), "{args:?}: {err}");
    }
    let dir = std::env::temp_dir().join(format!("rpar-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let bad = dir.join("broken.ron");
    std::fs::write(&bad, "(name: \"x\",\n joints: [ (d: 0.1 ] )").expect("write");
    let (code, _, err) = rpar(&[
        "kin",
        "fk",
        "--robot",
        bad.to_str().expect("utf8"),
        "--q",
        "0,0,0,0,0,0",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("broken.ron:2:"), "{err}");
}

#[test]
fn unreachable_pose_exits_3_and_says_so() {
    let (code, out, err) = rpar(&["kin", "ik", "--pose", "3,0,0.5,1,0,0,0"]);
    assert_eq!(code, 3);
    assert_eq!(out["status"], "out_of_reach");
    assert_eq!(out["solutions"].as_array().map(Vec::len), Some(0));
    assert!(err.contains("out of reach"), "{err}");
}

#[test]
fn demo_runs_and_passes_its_checks() {
    let out = Command::new(env!("CARGO_BIN_EXE_rpar"))
        .output()
        .expect("run");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        out.status.success() && stdout.contains("all checks passed"),
        "exit {:?}\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        out.status.code()
    );
}

/// Hand-edited copies of the `UR5e`'s URDF that cannot be right: `rpar kin fk` and `rpar kin
/// gravity` exit 2 naming the file, the line, the joint or link and what was expected, and
/// print nothing on stdout (they used to print `null` poses and torques with exit 0).
#[test]
fn robot_files_that_cannot_be_right_exit_2_with_their_line() {
    let text = std::fs::read_to_string("assets/robots/ur5e/ur5e.urdf").expect("urdf");
    let dir = crate::common::tmp("cli_kin", "bad_urdf");
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let q = "0,-1.2,1.2,0,1.5,0";
    for (name, from, to, expected) in [
        (
            "nan_origin.urdf",
            "xyz=\"0 0 0.1625\"",
            "xyz=\"0 0 nan\"",
            "joint 'shoulder_pan_joint'",
        ),
        (
            "nan_mass.urdf",
            "<mass value=\"3.7\"/>",
            "<mass value=\"nan\"/>",
            "link 'shoulder_link'",
        ),
        (
            "negative_mass.urdf",
            "<mass value=\"3.7\"/>",
            "<mass value=\"-8\"/>",
            "at least 0 kg",
        ),
        (
            "inf_origin.urdf",
            "xyz=\"0 0 0.1625\"",
            "xyz=\"0 0 inf\"",
            "expected a finite number, found `inf`",
        ),
    ] {
        let at = text.find(from).expect("needle");
        let line = text[..at].lines().count();
        let file = dir.join(name);
        std::fs::write(&file, text.replacen(from, to, 1)).expect("write");
        let robot = file.to_str().expect("utf-8");
        for verb in ["fk", "gravity"] {
            let (code, out, stderr) = rpar(&["kin", verb, "--robot", robot, "--q", q]);
            assert_eq!(code, 2, "{name} {verb}: {stderr}");
            assert_eq!(out, Value::Null, "{name} {verb}: nothing on stdout");
            assert!(
                stderr.contains(&format!("{name}:{line}:")),
                "{name}: {stderr}"
            );
            assert!(stderr.contains(expected), "{name}: {stderr}");
        }
    }
}

/// A URDF whose joints loop back (the base's fixed joint hung under the forearm): exit 2, the
/// file named, the cycle spelled out link by link, nothing on stdout.
#[test]
fn a_robot_file_whose_joints_form_a_cycle_exits_2_naming_the_cycle() {
    let text = std::fs::read_to_string("assets/robots/ur5e/ur5e.urdf").expect("urdf");
    let from = "<joint name=\"base_link-base_link_inertia\" type=\"fixed\">\n        <parent link=\"base_link\"/>";
    assert!(text.contains(from), "the base's fixed joint");
    let looped = text.replacen(
        from,
        "<joint name=\"base_link-base_link_inertia\" type=\"fixed\">\n        <parent link=\"forearm_link\"/>",
        1,
    );
    let dir = crate::common::tmp("cli_kin", "cycle_urdf");
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let file = dir.join("cycle.urdf");
    std::fs::write(&file, looped).expect("write");
    let robot = file.to_str().expect("utf-8");
    for verb in ["fk", "gravity"] {
        let (code, out, stderr) =
            rpar(&["kin", verb, "--robot", robot, "--q", "0,-1.2,1.2,0,1.5,0"]);
        assert_eq!(code, 2, "{verb}: {stderr}");
        assert_eq!(out, Value::Null, "{verb}: nothing on stdout");
        assert!(stderr.contains("cycle.urdf"), "{stderr}");
        assert!(
            stderr.contains("form a cycle")
                && stderr.contains("forearm_link → base_link_inertia → shoulder_link"),
            "{stderr}"
        );
    }
}
