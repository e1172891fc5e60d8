//! Scene files: the default scene loads with its robot, camera and marker map, and broken
//! scenes fail before anything is rendered or written, naming the file, line and column or the
//! field, and what was expected.

use crate::common;

use std::path::Path;

use rpar_scene::Scene;

#[test]
fn the_default_scene_loads() {
    let s = Scene::load(Path::new("scenes/default.ron")).expect("default scene");
    assert_eq!(s.robot.name, "irb120");
    assert!(s.robots.iter().any(|r| r.name == "puma560"));
    assert_eq!(s.start, s.robot.home);
    assert!(s.map.by_id(1).and_then(|m| m.tip).is_some());
}

fn broken(tag: &str, text: &str) -> (i32, String, bool) {
    let dir = common::tmp("scene_files", tag);
    std::fs::create_dir_all(&dir).expect("dir");
    let scene = dir.join("scene.ron");
    std::fs::write(&scene, text).expect("write");
    let out = dir.join("shot.png");
    let (code, _, stderr) = common::run(&[
        "screenshot",
        scene.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
    ]);
    (
        code,
        stderr,
        out.exists() || out.with_extension("json").exists(),
    )
}

const GOOD_TAIL: &str = r#"camera: Synthetic((eye: (1.0, -0.6, 1.0), target: (0.2, 0.0, 0.2))),
    markers: "MAP",
)"#;

fn scene(head: &str) -> String {
    let map = std::fs::canonicalize("assets/markers/bench.ron").expect("map");
    format!(
        "(\n    version: 1,\n    {head}\n    {}",
        GOOD_TAIL.replace("MAP", map.to_str().expect("utf-8"))
    )
}

#[test]
fn broken_scenes_fail_clearly_and_write_nothing() {
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "syntax",
            "(\n    version: 1,\n    robot: (name: \"irb120\"\n".into(),
            vec!["scene.ron:", "expected a scene"],
        ),
        (
            "unknown_field",
            scene("robot: (name: \"irb120\"),\n    speed: 3,"),
            vec!["scene.ron:4:", "speed"],
        ),
        (
            "unknown_robot",
            scene("robot: (name: \"abb_x9\"),"),
            vec!["robot:", "abb_x9"],
        ),
        (
            "start_past_limits",
            scene("robot: (name: \"irb120\", start_deg: [0.0, 0.0, 0.0, 0.0, 200.0, 0.0]),"),
            vec!["robot.start_deg", "outside the limits"],
        ),
        (
            "missing_map",
            scene("robot: (name: \"irb120\"),").replace("bench.ron", "nope.ron"),
            vec!["markers:", "nope.ron"],
        ),
        (
            "unreachable_pose",
            scene(
                "robot: (name: \"irb120\"),\n    tasks: [(name: \"far\", configurations: [Joints([0.0, 0.0, 0.0, 0.0, 30.0, 0.0]), Pose(xyz: (2.0, 0.0, 0.3), rpy_deg: (180.0, 0.0, 0.0))])],",
            ),
            vec!["tasks[0] (far).configurations[1]", "out of reach"],
        ),
        (
            "version",
            scene("robot: (name: \"irb120\"),").replace("version: 1", "version: 7"),
            vec!["version 7"],
        ),
    ];
    for (tag, text, expect) in cases {
        let (code, stderr, wrote) = broken(tag, &text);
        assert_eq!(code, 2, "{tag}: {stderr}");
        for e in expect {
            assert!(stderr.contains(e), "{tag}: expected '{e}' in: {stderr}");
        }
        assert!(!wrote, "{tag}: wrote output");
    }
}
