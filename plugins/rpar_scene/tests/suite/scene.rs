//! The scene format on its own: a scene resolves its pose configurations by IK to joints whose
//! forward kinematics is the pose, paints its strokes into r0 spheres, and every kind of bad
//! scene is refused with the file, the place and what was expected.

use std::path::{Path, PathBuf};

use rpar_core::pose;
use rpar_core::rng::SplitMix64;
use rpar_scene::{Scene, SceneError};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

const HEAD: &str = r#"(
    version: 1,
    robot: (name: "irb120"),
    camera: Synthetic((eye: (0.95, -0.62, 1.05), target: (0.18, 0.0, 0.22))),
    markers: "../assets/markers/bench.ron","#;

fn parse(body: &str) -> Result<Scene, SceneError> {
    Scene::from_str(&format!("{HEAD}\n{body}\n)"), &dir().join("test.ron"))
}

#[test]
fn poses_resolve_to_joints_that_reach_them_and_strokes_paint_r0_spheres() {
    let scene = parse(
        r#"cfv: (strokes: [Line(from: (0.3, 0.0, 0.3), to: (0.5, 0.0, 0.3), step: 0.05, radius: 0.06)],
                 margins: (robot: 0.002, tracking: 0.005, modelling: 0.005)),
           tasks: [(name: "move", configurations: [
               Joints([0.0, 10.0, 10.0, 0.0, 40.0, 0.0]),
               Pose(xyz: (0.35, 0.1, 0.35), rpy_deg: (180.0, 0.0, 90.0)),
           ])],"#,
    )
    .expect("a good scene");
    let (_, qs) = &scene.tasks[0];
    assert_eq!(qs[0][1], 10f64.to_radians());
    let want = pose::from_xyz_rpy(
        [0.35, 0.1, 0.35],
        [180f64.to_radians(), 0.0, 90f64.to_radians()],
    );
    let (dp, da) = pose::distance(&scene.robot.fk(&qs[1]), &want);
    assert!(dp < 1e-9 && da < 1e-9, "{dp} m, {da} rad");
    let spheres = scene.cfv.spheres();
    assert_eq!(spheres.len(), 5, "samples every 5 cm from 0.3 to 0.5 m");
    for (i, s) in spheres.iter().enumerate() {
        assert!((s.center.x - (0.3 + 0.05 * i as f64)).abs() < 1e-12);
        assert!((s.radius - 0.048).abs() < 1e-12, "r0 = r − (2 + 5 + 5) mm");
    }
}

#[test]
fn bad_scenes_name_the_file_the_place_and_what_was_expected() {
    let cases: [(&str, &str); 6] = [
        ("tasks: [(name: \"a\" configurations: [])],", "test.ron:6:"),
        (
            "tasks: [(name: \"a\", configurations: [Joints([0.0, 0.0])])],",
            "tasks[0] (a): expected a start and a goal",
        ),
        (
            "tasks: [(name: \"a\", configurations: [Joints([0.0, 0.0]), Joints([0.0])])],",
            "tasks[0] (a).configurations[0]: 2 values, expected 6 joint angles",
        ),
        (
            "tasks: [(name: \"a\", configurations: [Joints([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), Pose(xyz: (3.0, 0.0, 0.3), rpy_deg: (0.0, 0.0, 0.0))])],",
            "tasks[0] (a).configurations[1]: pose out of reach",
        ),
        (
            "session: (methodology: ClassI, step: \"painting\"),",
            "session.step: 'painting' is not a step; expected one of familiarise",
        ),
        (
            "expect: [PathFound(\"nothing\")],",
            "expect[0]: no task or curve named 'nothing'",
        ),
    ];
    for (body, want) in cases {
        let e = parse(body).expect_err(body).to_string();
        assert!(
            e.contains("test.ron") && e.contains(want),
            "{e}\nexpected: {want}"
        );
    }
    let e = Scene::from_str(
        &format!("{}\n)", HEAD.replace("version: 1", "version: 7")),
        Path::new("v.ron"),
    )
    .expect_err("version");
    assert!(matches!(e, SceneError::Version { found: 7, .. }), "{e}");
    let e = Scene::load(Path::new("/nonexistent/scene.ron")).expect_err("missing");
    assert!(matches!(e, SceneError::Read { .. }), "{e}");
}

/// Mutated scene text (bytes changed, dropped and inserted, one to four at a time) is refused
/// or read, never a panic. The mutations go into Fig. 15's scene itself, its comments taken out
/// first (a mutation inside a comment leaves the same scene), with its strokes sampled at the
/// probe's radius instead of half of it: painting the scene's 597 spheres took 44 ms a read,
/// most of this test's time, and tested nothing of the parser (the painting has its own tests).
/// 1,500 mutations in two tests of 750, which run side by side.
fn mutated_scenes_never_panic(seed: u64, count: usize) {
    let path = dir().join("pick_place_miniature.ron");
    let base: String = std::fs::read_to_string(&path)
        .expect("Fig. 15's scene")
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .filter(|l| !l.trim().is_empty())
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .replace("step: 0.04", "step: 0.08");
    let scene = Scene::from_str(&base, &path).expect("the scene without its comments reads");
    assert_eq!(scene.tasks.len(), 2, "both tasks");
    assert!(scene.cfv.len() > 40, "strokes painted: {}", scene.cfv.len());
    let bytes = base.as_bytes();
    let alphabet = b"()[]{},:.-0123456789eE \n\"abcxyz_";
    let mut rng = SplitMix64::new(seed);
    let mutated = dir().join("mutated.ron");
    let mut read = 0;
    for _ in 0..count {
        let mut b = bytes.to_vec();
        for _ in 0..1 + rng.next_u64() % 4 {
            let i = (rng.next_u64() as usize) % b.len();
            match rng.next_u64() % 3 {
                0 => b[i] = alphabet[(rng.next_u64() as usize) % alphabet.len()],
                1 => {
                    b.remove(i);
                }
                _ => b.insert(i, alphabet[(rng.next_u64() as usize) % alphabet.len()]),
            }
        }
        let text = String::from_utf8_lossy(&b);
        read += usize::from(Scene::from_str(&text, &mutated).is_ok());
    }
    eprintln!("{read} of {count} mutated scenes read");
}

#[test]
fn the_scene_parser_never_panics_on_mutated_input() {
    mutated_scenes_never_panic(99, 750);
}

#[test]
fn the_scene_parser_never_panics_on_more_mutated_input() {
    mutated_scenes_never_panic(100, 750);
}
