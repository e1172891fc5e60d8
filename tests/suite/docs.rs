//! The docs cannot drift from the readers: every RON block of README.md and `docs/*.md` is
//! marked with what it is (`ron scene`, `ron scene-fragment`, `ron robot`, `ron robot-urdf`,
//! `ron markers`) and read by the reader rpar uses for that kind of file; every JSON block is
//! parsed. An unmarked block fails.

use std::path::{Path, PathBuf};

use rpar_core::RobotModel;
use rpar_core::tracking::MarkerMap;
use rpar_scene::{Scene, SceneFile};

/// The fenced blocks of a Markdown file: (line of the fence, info string, text).
fn blocks(path: &Path) -> Vec<(usize, String, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = Vec::new();
    let mut open: Option<(usize, String, String)> = None;
    for (i, line) in text.lines().enumerate() {
        match (&mut open, line.strip_prefix("```")) {
            (None, Some(info)) => open = Some((i + 1, info.trim().to_string(), String::new())),
            (Some(_), Some("")) => out.extend(open.take()),
            (Some((_, _, body)), _) => {
                body.push_str(line);
                body.push('\n');
            }
            (None, None) => {}
        }
    }
    assert!(
        open.is_none(),
        "{}: a block is never closed",
        path.display()
    );
    out
}

fn docs() -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md")];
    if let Ok(dir) = std::fs::read_dir("docs") {
        let mut md: Vec<PathBuf> = dir
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "md"))
            .collect();
        md.sort();
        files.extend(md);
    }
    files
}

#[test]
fn every_ron_and_json_block_of_the_docs_is_read_by_rpar_s_own_readers() {
    let dir = crate::common::tmp("docs", "blocks");
    std::fs::create_dir_all(&dir).expect("tmp");
    let mut read = 0;
    for file in docs() {
        let all = blocks(&file);
        // A scene fragment is read inside the last whole scene before it.
        let mut last_scene: Option<String> = None;
        for (line, info, text) in all {
            let at = format!("{}:{line}", file.display());
            let mut words = info.split_whitespace();
            match (words.next(), words.next()) {
                (Some("json"), _) => {
                    serde_json::from_str::<serde_json::Value>(&text)
                        .unwrap_or_else(|e| panic!("{at}: {e}"));
                }
                (Some("ron"), Some("scene")) => {
                    Scene::from_str(&text, Path::new("scenes/readme.ron"))
                        .unwrap_or_else(|e| panic!("{at}: {e}"));
                    last_scene = Some(text);
                }
                (Some("ron"), Some("scene-fragment")) => {
                    let whole = last_scene
                        .as_deref()
                        .unwrap_or_else(|| panic!("{at}: a fragment with no scene before it"));
                    let end = whole.rfind(')').expect("a scene ends with )");
                    let merged = format!("{}{text})\n", &whole[..end]);
                    rpar_core::io::from_ron::<SceneFile>(
                        &merged,
                        Path::new("scenes/readme.ron"),
                        "a scene",
                    )
                    .unwrap_or_else(|e| panic!("{at}: {e}"));
                }
                (Some("ron"), Some("robot")) => {
                    let r = RobotModel::from_ron_str(&text, Path::new("assets/robots/readme.ron"))
                        .unwrap_or_else(|e| panic!("{at}: {e}"));
                    assert_eq!(r.dof(), 6, "{at}");
                }
                (Some("ron"), Some("robot-urdf")) => {
                    // Beside a URDF with the links it names (the UR5e's, with the collision
                    // mesh its `collision_parts` read).
                    std::fs::copy("assets/robots/ur5e/ur5e.urdf", dir.join("robot.urdf"))
                        .expect("urdf");
                    std::fs::create_dir_all(dir.join("collision")).expect("dir");
                    std::fs::copy(
                        "assets/robots/ur5e/collision/forearm.obj",
                        dir.join("collision/forearm.obj"),
                    )
                    .expect("mesh");
                    let f = dir.join(format!("robot_{line}.ron"));
                    std::fs::write(&f, &text).expect("write");
                    RobotModel::from_file(&f).unwrap_or_else(|e| panic!("{at}: {e}"));
                }
                (Some("ron"), Some("markers")) => {
                    MarkerMap::from_ron_str(&text, Path::new("assets/markers/readme.ron"))
                        .unwrap_or_else(|e| panic!("{at}: {e}"));
                }
                (Some("ron"), other) => {
                    panic!("{at}: a RON block marked {other:?}: say what it is")
                }
                _ => continue,
            }
            read += 1;
        }
    }
    assert!(read >= 6, "{read} blocks read");
}

/// The docs' robot file example is the built-in PUMA 560's own numbers: the same FK and gravity
/// torques at random joints.
#[test]
fn the_docs_robot_file_example_is_the_built_in_puma() {
    let (file, line, text) = docs()
        .into_iter()
        .flat_map(|f| blocks(&f).into_iter().map(move |b| (f.clone(), b)))
        .find(|(_, (_, info, _))| info == "ron robot")
        .map(|(f, (line, _, text))| (f, line, text))
        .expect("a robot block");
    let r = RobotModel::from_ron_str(&text, Path::new("assets/robots/readme.ron"))
        .unwrap_or_else(|e| panic!("{}:{line}: {e}", file.display()));
    let puma = RobotModel::load("puma560").expect("puma560");
    let mut rng = rpar_core::rng::SplitMix64::new(3);
    for _ in 0..50 {
        let q = rpar_core::Joints::from_fn(6, |i| {
            rng.range(puma.links[i].limits.0, puma.links[i].limits.1)
        });
        let (dp, da) = rpar_core::pose::distance(&r.fk(&q), &puma.fk(&q));
        assert!(dp < 1e-12 && da < 1e-12, "FK at {q:?}");
        assert!((r.gravity_torque(&q) - puma.gravity_torque(&q)).norm() < 1e-9);
    }
}

/// The README is the overview; the reference lives in `docs/`.
#[test]
fn the_readme_is_an_overview_of_at_most_300_lines() {
    let n = std::fs::read_to_string("README.md")
        .expect("README")
        .lines()
        .count();
    assert!(n <= 300, "README.md has {n} lines");
}
