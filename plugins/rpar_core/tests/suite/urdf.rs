//! URDF robots against independent truth: a URDF of the PUMA 560 against the Robotics
//! Toolbox's published `gravload` and the textbook DH chain; finite differences for the
//! Jacobian and the potential energy of the shipped `ur5e` and `panda`; IK round trips on every
//! solver family; and each bad URDF's own error.

use crate::common;

use std::f64::consts::{FRAC_PI_4, PI};
use std::path::{Path, PathBuf};

use rpar_core::pose;
use rpar_core::rng::SplitMix64;
use rpar_core::robot::urdf::{LoadOptions, PackagePaths, UrdfError, from_urdf_str};
use rpar_core::robot::{Geometry, Solver};
use rpar_core::{Joints, RobotModel};

use common::{random_q, wrap};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/urdf")
        .join(name)
}

fn puma_urdf() -> RobotModel {
    RobotModel::load(data("puma560.urdf").to_str().expect("utf8")).expect("PUMA URDF loads")
}

#[test]
fn puma_urdf_matches_the_toolbox_gravload_and_the_dh_chain() {
    let r = puma_urdf();
    assert_eq!(r.dof(), 6);
    assert!(
        matches!(r.solver, Solver::SphericalWrist(_)),
        "{:?}",
        r.solver
    );
    let qn = Joints::from([0.0, FRAC_PI_4, PI, 0.0, FRAC_PI_4, 0.0]);
    let tau = r.gravity_torque(&qn);
    let published = [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0];
    for j in 0..6 {
        assert!(
            (tau[j] - published[j]).abs() < 1e-4,
            "joint {}: {} vs {}",
            j + 1,
            tau[j],
            published[j]
        );
    }
    // The same tool pose as the DH built-in everywhere (the URDF writes angles to 9 digits).
    let dh = RobotModel::load("puma560").expect("built-in");
    let mut rng = SplitMix64::new(9);
    for _ in 0..500 {
        let q = Joints::from_fn(6, |_| rng.range(-PI, PI));
        let (dp, da) = pose::distance(&r.fk(&q), &dh.fk(&q));
        assert!(dp < 1e-8 && da < 1e-8, "{dp:e} {da:e}");
    }
}

#[test]
fn analytic_families_return_the_original_configuration() {
    for r in [puma_urdf(), RobotModel::load("ur5e").expect("ur5e")] {
        let mut rng = SplitMix64::new(4);
        for _ in 0..500 {
            let q = random_q(&r, &mut rng);
            let t = r.fk(&q);
            let sols = r.ik(&t, &r.home).expect("reachable");
            for s in &sols {
                let (dp, da) = pose::distance(&r.fk(&s.q), &t);
                assert!(dp < 1e-9 && da < 1e-9, "{}: {dp:e} {da:e}", r.name);
                assert!(r.within_limits(&s.q, 0.0));
            }
            assert!(
                sols.iter()
                    .any(|s| (0..6).all(|i| wrap(s.q[i] - q[i]).abs() < 1e-7)),
                "{}: q {q:?} not among {} solutions",
                r.name,
                sols.len()
            );
        }
    }
}

#[test]
fn shipped_robots_have_finite_difference_jacobians_and_gravity() {
    let h = 1e-6;
    for name in ["ur5e", "panda"] {
        let r = RobotModel::load(name).expect(name);
        assert!(r.warnings.is_empty(), "{name}: {:?}", r.warnings);
        assert!(r.links.iter().map(|l| l.mass).sum::<f64>() > 10.0);
        let mut rng = SplitMix64::new(2);
        for _ in 0..50 {
            let q = random_q(&r, &mut rng);
            let j = r.jacobian(&q);
            assert_eq!(j.ncols(), r.dof());
            let tau = r.gravity_torque(&q);
            for c in 0..r.dof() {
                let (mut qp, mut qm) = (q, q);
                qp[c] += h;
                qm[c] -= h;
                let (tp, tm) = (r.fk(&qp), r.fk(&qm));
                let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
                for k in 0..3 {
                    assert!((j[(k, c)] - v[k]).abs() < 1e-7, "{name} v col {c}");
                    assert!((j[(k + 3, c)] - w[k]).abs() < 1e-7, "{name} w col {c}");
                }
                let grad = (r.potential_energy(&qp) - r.potential_energy(&qm)) / (2.0 * h);
                assert!(
                    (tau[c] - grad).abs() < 1e-5,
                    "{name} joint {c}: {} vs {grad}",
                    tau[c]
                );
            }
        }
    }
}

#[test]
fn the_panda_reaches_poses_across_its_redundancy() {
    let r = RobotModel::load("panda").expect("panda");
    assert_eq!(r.dof(), 7);
    assert!(matches!(r.solver, Solver::Redundant { .. }));
    let mut rng = SplitMix64::new(8);
    for _ in 0..40 {
        let q = random_q(&r, &mut rng);
        let t = r.fk(&q);
        // Following the probe: from nearby joints.
        let near = q + Joints::from_fn(7, |_| rng.range(-0.05, 0.05));
        let s = r.ik_nearest(&t, &near).expect("from nearby");
        let (dp, da) = pose::distance(&r.fk(&s.q), &t);
        assert!(dp < 1e-9 && da < 1e-9, "{dp:e} {da:e}");
        assert!(r.within_limits(&s.q, 0.0));
        // Every solution from the home: distinct, ordered, each reaching the pose.
        let all = r.ik(&t, &r.home).expect("from home");
        for w in all.windows(2) {
            assert!(w[0].distance_to_seed <= w[1].distance_to_seed);
            assert!((w[0].q - w[1].q).amax() > 1e-6);
        }
        for s in &all {
            let (dp, da) = pose::distance(&r.fk(&s.q), &t);
            assert!(dp < 1e-9 && da < 1e-9);
            assert!(r.within_limits(&s.q, 0.0));
        }
    }
}

#[test]
fn the_numerical_family_reaches_poses_of_a_six_joint_arm_without_closed_form() {
    // The PUMA URDF with a 5 cm offset at the wrist: no spherical wrist any more.
    let text = std::fs::read_to_string(data("puma560.urdf")).expect("read");
    let text = text.replacen(
        r#"<joint name="j6" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0.000000000"#,
        r#"<joint name="j6" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0.050000000"#,
        1,
    );
    let r = from_urdf_str(&text, &data("offset.urdf"), &LoadOptions::default()).expect("loads");
    assert_eq!(r.solver, Solver::Numerical);
    let mut rng = SplitMix64::new(6);
    for _ in 0..30 {
        let q = random_q(&r, &mut rng);
        let t = r.fk(&q);
        let sols = r.ik(&t, &q).expect("reachable");
        assert!(sols[0].distance_to_seed < 1e-6, "the seed itself first");
        for s in &sols {
            let (dp, da) = pose::distance(&r.fk(&s.q), &t);
            assert!(dp < 1e-9 && da < 1e-9);
        }
    }
}

#[test]
fn hyphenated_packages_resolve_from_the_urdf_folders() {
    let r = RobotModel::load("panda").expect("panda");
    let meshes: Vec<_> = r
        .visuals
        .iter()
        .filter_map(|v| match &v.geometry {
            Geometry::Mesh { path, uri, .. } => Some((path.clone(), uri.clone())),
            _ => None,
        })
        .collect();
    assert!(meshes.len() >= 9);
    for (p, uri) in &meshes {
        assert!(uri.starts_with("package://example-robot-data/"));
        assert!(p.as_ref().is_some_and(|p| p.is_file()), "{uri}");
    }
    // Fingers are off the chain and drawn.
    assert!(r.off_chain.iter().any(|o| o.name.contains("finger")));
    // An explicit package path wins; an unknown package is not found.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/panda");
    let p = PackagePaths {
        explicit: vec![("pkg-x".into(), dir.join("example-robot-data"))],
        search: vec![],
    };
    let uri = "package://pkg-x/robots/panda_description/meshes/visual/link0.dae";
    assert!(p.resolve(uri, Path::new("/nowhere")).is_some());
    assert!(
        p.resolve("package://nope/x.stl", Path::new("/nowhere"))
            .is_none()
    );
}

fn bad(text: &str) -> UrdfError {
    from_urdf_str(text, Path::new("bad.urdf"), &LoadOptions::default()).expect_err("refused")
}

fn arm(joints: usize, extra: &str) -> String {
    let mut s = String::from("<robot name=\"t\">\n<link name=\"l0\"/>\n");
    for i in 1..=joints {
        s.push_str(&format!(
            "<link name=\"l{i}\"/>\n<joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/><origin xyz=\"0 0 0.1\"/><axis xyz=\"0 {} 1\"/><limit lower=\"-3\" upper=\"3\" velocity=\"1\"/></joint>\n",
            i - 1,
            i % 2
        ));
    }
    s.push_str(extra);
    s.push_str("</robot>\n");
    s
}

#[test]
fn bad_urdfs_each_give_their_own_error() {
    match bad("<robot name=\"x\">\n<link name=\"a\">\n</robot>") {
        UrdfError::Xml { line, .. } => assert_eq!(line, 3),
        e => panic!("{e}"),
    }
    let x = "<robot name=\"x\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">\n<link name=\"a\"/>\n<xacro:macro name=\"m\"/>\n</robot>";
    match bad(x) {
        e @ UrdfError::Xacro { line: 3, .. } => assert!(e.to_string().contains("xacro")),
        e => panic!("{e}"),
    }
    let x = "<robot name=\"x\">\n<link name=\"a\">\n<visual><geometry><box size=\"${s} 1 1\"/></geometry></visual></link>\n</robot>";
    assert!(matches!(bad(x), UrdfError::Xacro { line: 3, .. }));
    match bad(&arm(5, "")) {
        e @ UrdfError::JointCount { found: 5, .. } => assert!(e.to_string().contains("bad.urdf")),
        e => panic!("{e}"),
    }
    let no_limits = arm(6, "").replace(
        "<limit lower=\"-3\" upper=\"3\" velocity=\"1\"/></joint>\n<link name=\"l4\"",
        "</joint>\n<link name=\"l4\"",
    );
    match bad(&no_limits) {
        UrdfError::Joint { joint, line, .. } => {
            assert_eq!(joint, "j3");
            assert_eq!(line, 8);
        }
        e => panic!("{e}"),
    }
    assert!(matches!(
        from_urdf_str(
            &arm(6, ""),
            Path::new("t.urdf"),
            &LoadOptions {
                tip: Some("nope".into()),
                ..LoadOptions::default()
            }
        ),
        Err(UrdfError::Tip { .. })
    ));
    // A missing mesh is a warning: the kinematics load.
    let m = arm(
        6,
        "<link name=\"l7\"><visual><geometry><mesh filename=\"package://gone/x.stl\"/></geometry></visual></link>\n<joint name=\"f\" type=\"fixed\"><parent link=\"l6\"/><child link=\"l7\"/></joint>\n",
    );
    let r = from_urdf_str(&m, Path::new("t.urdf"), &LoadOptions::default()).expect("loads");
    assert_eq!(r.dof(), 6);
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("package://gone/x.stl"))
    );
}

#[test]
fn collision_meshes_become_boxes_that_hold_every_vertex() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/ur5e");
    let wrapper = "(urdf: \"ur5e.urdf\", collision_parts: [\"forearm_link\", \"wrist_3_link\"])";
    let path = dir.join("collision_test.ron");
    let r = rpar_core::robot::urdf::from_wrapper_str(wrapper, &path, &PackagePaths::default())
        .expect("loads");
    assert_eq!(r.critical_parts.len(), 2);
    let urdf = std::fs::read_to_string(dir.join("ur5e.urdf")).expect("urdf");
    for (part, file) in r.critical_parts.iter().zip(["forearm.obj", "wrist3.obj"]) {
        let v =
            rpar_core::robot::collision::mesh_vertices(&dir.join("collision").join(file), [1.0; 3])
                .expect("mesh");
        let rpar_core::cfv::Shape::Cuboid { half } = part.shape else {
            panic!("a box")
        };
        let link = if file == "forearm.obj" {
            "forearm_link"
        } else {
            "wrist_3_link"
        };
        let at = r.links.iter().position(|l| l.name == link).expect("link") + 1;
        assert_eq!(part.frame, at, "fixed to its link");
        // Every vertex, placed by the URDF's collision origin in the link frame, is inside the
        // box (read independently with urdf-rs).
        let parsed = urdf_rs::read_from_string(&urdf.replace("drake:", "")).expect("parse");
        let c = &parsed
            .links
            .iter()
            .find(|l| l.name == link)
            .expect("link")
            .collision[0];
        let origin = pose::from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0);
        for p in &v {
            let q = part.offset.inverse() * (origin * nalgebra::Point3::from(*p));
            for k in 0..3 {
                assert!(
                    q[k].abs() <= half[k],
                    "{file}: vertex outside by {}",
                    q[k].abs() - half[k]
                );
            }
        }
        assert!(half.iter().all(|h| *h > 0.0));
    }
}

#[test]
fn a_negative_axis_turns_its_joint_the_other_way_and_keeps_the_closed_form() {
    // Joint 3 (parallel to joint 2: the extraction flips its DH direction) or joint 4 of the PUMA
    // URDF about −z: FK at q equals the original at q with that joint negated, the geometry is
    // still a spherical wrist, and IK returns the configuration.
    let text = std::fs::read_to_string(data("puma560.urdf")).expect("read");
    let original = puma_urdf();
    for (name, j) in [("j3", 2), ("j4", 3)] {
        let tag = format!(r#"<joint name="{name}""#);
        let line = text.lines().find(|l| l.contains(&tag)).expect("joint");
        let negated = line.replacen(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 -1"/>"#, 1);
        let flipped = text.replacen(line, &negated, 1);
        assert_ne!(flipped, text);
        let r =
            from_urdf_str(&flipped, &data("flipped.urdf"), &LoadOptions::default()).expect("loads");
        assert!(
            matches!(r.solver, Solver::SphericalWrist(_)),
            "{name}: {:?}",
            r.solver
        );
        let mut rng = SplitMix64::new(12);
        for _ in 0..200 {
            let q = random_q(&r, &mut rng);
            let mut mirrored = q;
            mirrored[j] = -q[j];
            let (dp, da) = pose::distance(&r.fk(&q), &original.fk(&mirrored));
            assert!(dp < 1e-12 && da < 1e-12);
            let sols = r.ik(&r.fk(&q), &r.home).expect("reachable");
            assert!(
                sols.iter()
                    .any(|s| (0..6).all(|i| wrap(s.q[i] - q[i]).abs() < 1e-7)),
                "{name}: {q:?}"
            );
        }
    }
}

/// The shipped UR5e's URDF with one edit, loaded where its meshes are.
fn edited_ur5e(edit: impl Fn(&str) -> String) -> Result<RobotModel, UrdfError> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/ur5e");
    let text = std::fs::read_to_string(dir.join("ur5e.urdf")).expect("urdf");
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit applies");
    from_urdf_str(&edited, &dir.join("edited.urdf"), &LoadOptions::default())
}

/// The 1-based line of the first occurrence of `needle` in the shipped UR5e's URDF.
fn ur5e_line(needle: &str) -> u32 {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/ur5e");
    let text = std::fs::read_to_string(dir.join("ur5e.urdf")).expect("urdf");
    let at = text.find(needle).expect("needle");
    text[..at].lines().count() as u32 + u32::from(text[..at].ends_with('\n'))
}

#[test]
fn numbers_that_cannot_be_right_are_refused_with_their_line_and_owner() {
    // A joint origin of `0 0 nan`, a mass of nan, a mass of −8 kg, an infinite axis, and an
    // inertia tensor with a negative moment: each names its line, its joint or link and what
    // was expected.
    let cases: [(&str, &str, &str, &str); 5] = [
        (
            "<origin rpy=\"0 0 0\" xyz=\"0 0 0.1625\"/>",
            "<origin rpy=\"0 0 0\" xyz=\"0 0 nan\"/>",
            "joint 'shoulder_pan_joint'",
            "expected a finite number, found `nan`",
        ),
        (
            "<mass value=\"3.7\"/>",
            "<mass value=\"nan\"/>",
            "link 'shoulder_link'",
            "expected a finite number",
        ),
        (
            "<mass value=\"3.7\"/>",
            "<mass value=\"-8\"/>",
            "link 'shoulder_link'",
            "expected a mass of at least 0 kg, found -8 kg",
        ),
        (
            "<axis xyz=\"0 0 1\"/>",
            "<axis xyz=\"0 0 inf\"/>",
            "joint 'shoulder_pan_joint'",
            "expected a finite number, found `inf`",
        ),
        (
            "ixx=\"0.00443333156\"",
            "ixx=\"-0.00443333156\"",
            "link 'base_link_inertia'",
            "not positive semi-definite",
        ),
    ];
    for (from, to, owner, expected) in cases {
        let line = ur5e_line(from);
        let e = edited_ur5e(|t| t.replacen(from, to, 1)).expect_err(to);
        let text = e.to_string();
        match &e {
            UrdfError::Value {
                line: l, owner: o, ..
            } => {
                assert_eq!((*l, o.as_str()), (line, owner), "{text}");
            }
            other => panic!("{to}: expected a value error, got {other}"),
        }
        assert!(text.contains(expected), "{text}");
        assert!(text.contains(&format!("edited.urdf:{line}:")), "{text}");
    }
}

#[test]
fn a_cycle_and_a_link_with_two_parents_are_named_as_such() {
    // Re-parenting base_link under tool0 closes a loop through the whole arm.
    let cycle = edited_ur5e(|t| {
        t.replacen(
            "<link name=\"tool0\"/>",
            "<link name=\"tool0\"/>\n    <joint name=\"loop\" type=\"fixed\"><parent link=\"tool0\"/><child link=\"base_link\"/></joint>",
            1,
        )
    })
    .expect_err("a cycle");
    let text = cycle.to_string();
    assert!(matches!(cycle, UrdfError::Tree { .. }), "{text}");
    assert!(text.contains("the joints form a cycle: "), "{text}");
    assert!(text.contains("tool0 → base_link"), "{text}");
    assert!(!text.contains("movable joints"), "{text}");
    // A second parent for the shoulder.
    let two = edited_ur5e(|t| {
        t.replacen(
            "<link name=\"tool0\"/>",
            "<link name=\"tool0\"/>\n    <joint name=\"second\" type=\"fixed\"><parent link=\"tool0\"/><child link=\"shoulder_link\"/></joint>",
            1,
        )
    })
    .expect_err("two parents");
    let text = two.to_string();
    assert!(
        text.contains("link 'shoulder_link' has two parents"),
        "{text}"
    );
    assert!(
        text.contains("joint 'shoulder_pan_joint'") && text.contains("joint 'second'"),
        "{text}"
    );
}
