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

/// A scene that records a registration restores it in the window: the robot plugin keeps its
/// residual and σ (which the paint step offers as eq. (3)'s robot error), and forgets the last
/// session's pairs; a scene without one forgets it.
#[test]
fn a_scene_s_registration_is_restored_in_the_window() {
    use bevy::prelude::*;
    use rpar::scene_apply::SceneRequests;
    use rpar_robot::{RecordedPair, RecordedRegistration, RegisterCommand, RobotRegistration};
    let mut scene = Scene::load(Path::new("scenes/default.ron")).expect("default scene");
    let plain = SceneRequests::of(&scene, true, None);
    assert_eq!(plain.registration, RegisterCommand::Restore(None));
    scene.file.registration = Some(rpar_scene::RegistrationSpec {
        from: "pairs".into(),
        samples: 12,
        outliers: vec![3],
        rms_mm: 0.42,
        rms_deg: 0.05,
        sigma_mm: 0.11,
        sigma_deg: 0.01,
        previous_mount: None,
    });
    let recorded = RecordedRegistration {
        rms_mm: 0.42,
        sigma_mm: 0.11,
    };
    let requests = SceneRequests::of(&scene, true, None);
    assert_eq!(
        requests.registration,
        RegisterCommand::Restore(Some(recorded))
    );
    let mut app = rpar_schedule::testing::headless();
    app.init_state::<rpar_schedule::Step>();
    rpar_robot::add_builtin_robot(&mut app, "irb120").expect("built-in");
    app.update();
    app.world_mut()
        .resource_mut::<RobotRegistration>()
        .pairs
        .push(RecordedPair {
            q: rpar_core::Joints::zeros(6),
            observed: rpar_core::Pose::identity(),
        });
    app.world_mut().write_message(requests.registration);
    app.update();
    let reg = app.world().resource::<RobotRegistration>();
    assert!(
        reg.pairs.is_empty(),
        "the last session's pairs are forgotten"
    );
    assert_eq!(reg.residuals_mm(), Some((0.42, 0.11)));
    app.world_mut().write_message(plain.registration);
    app.update();
    assert_eq!(
        app.world().resource::<RobotRegistration>().residuals_mm(),
        None
    );
}
