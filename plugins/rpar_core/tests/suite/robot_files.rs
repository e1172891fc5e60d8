//! Robot files: the built-ins load, DH files become the same chain, and bad files give
//! errors that name the file, the position or field, and what was expected.

use std::path::Path;

use rpar_core::{RobotError, RobotModel};

fn parse(text: &str) -> Result<RobotModel, RobotError> {
    RobotModel::from_ron_str(text, Path::new("bad.ron"))
}

fn puma_text() -> &'static str {
    rpar_core::robot::builtin_source("puma560").expect("built-in")
}

#[test]
fn dh_files_become_the_same_chain() {
    // The DH product A_1···A_6 of the file's parameters, composed by hand, against the general
    // chain the file is turned into: every link frame followed by Tx(a_i)·Rx(α_i) is DH frame i.
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    let mut rng = rpar_core::rng::SplitMix64::new(3);
    for name in ["puma560", "irb120", "kr6r900"] {
        let r = RobotModel::load(name).expect("built-in");
        let chain = *r.solver.dh().expect("DH robots keep their DH chain");
        assert!(chain.exact);
        for _ in 0..200 {
            let q = rpar_core::Joints::from_fn(6, |_| rng.range(-3.0, 3.0));
            let f = r.fk_frames(&q);
            let mut t = r.mount;
            for (i, dh) in chain.dh.iter().enumerate() {
                t =
                    t * Isometry3::from_parts(
                        Translation3::new(0.0, 0.0, dh.d),
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q[i] + dh.offset),
                    ) * Isometry3::from_parts(
                        Translation3::new(dh.a, 0.0, 0.0),
                        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), dh.alpha),
                    );
                let frame = f.links[i + 1] * dh.after_joint();
                let (dp, da) = rpar_core::pose::distance(&frame, &t);
                assert!(dp < 1e-12 && da < 1e-12, "{name}: DH frame {}", i + 1);
            }
            let (dp, da) = rpar_core::pose::distance(&(t * r.tool), &r.fk(&q));
            assert!(dp < 1e-12 && da < 1e-12, "{name}: tool");
        }
    }
}

#[test]
fn files_on_disk_match_the_built_ins() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots");
    for (name, _) in rpar_core::robot::BUILTINS {
        let from_disk = RobotModel::load(dir.join(format!("{name}.ron")).to_str().expect("utf8"))
            .expect("load file");
        assert_eq!(&from_disk, &RobotModel::load(name).expect("built-in"));
    }
}

#[test]
fn unknown_robot_names_the_built_ins() {
    let e = RobotModel::load("no_such_robot").expect_err("unknown");
    let msg = e.to_string();
    assert!(
        msg.contains("no_such_robot") && msg.contains("puma560") && msg.contains("irb120"),
        "{msg}"
    );
}

#[test]
fn syntax_errors_give_line_and_column() {
    let text = puma_text().replacen("a: 0.4318,", "a: 0.4318 oops,", 1);
    let line = text
        .lines()
        .position(|l| l.contains("oops"))
        .expect("marker")
        + 1;
    match parse(&text) {
        Err(RobotError::Syntax(e)) => {
            assert_eq!(e.line, line);
            assert!(e.column > 1);
        }
        other => panic!("expected a syntax error, got {other:?}"),
    }
    let msg = parse(&text).expect_err("bad").to_string();
    assert!(msg.starts_with(&format!("bad.ron:{line}:")), "{msg}");
}

#[test]
fn missing_and_unknown_fields_are_named() {
    let text = puma_text().replacen("vmax_deg_s: 100.0, ", "", 1);
    let msg = parse(&text).expect_err("missing").to_string();
    assert!(msg.contains("vmax_deg_s"), "{msg}");
    let text = puma_text().replacen("mass: 17.4,", "mass: 17.4, colour: 3,", 1);
    let msg = parse(&text).expect_err("unknown").to_string();
    assert!(msg.contains("colour"), "{msg}");
}

#[test]
fn impossible_robots_are_rejected_with_the_field() {
    let cases = [
        (
            "limits_deg: (-110.0, 110.0)",
            "limits_deg: (110.0, -110.0)",
            "joints[1].limits_deg",
        ),
        ("mass: 17.4", "mass: -17.4", "joints[1].mass"),
        (
            "mass: 17.4",
            "effort_nm: -97.6, mass: 17.4",
            "joints[1].effort_nm",
        ),
        (
            "inertia: (0.13, 0.524, 0.539",
            "inertia: (-0.13, 0.524, 0.539",
            "joints[1].inertia",
        ),
        ("radius: 0.04", "radius: 0.0", "end_effector"),
        (
            "home_deg: [0.0, 45.0, -135.0, 0.0, -45.0, 0.0]",
            "home_deg: [0.0, 45.0]",
            "home_deg",
        ),
        (
            "home_deg: [0.0, 45.0, -135.0, 0.0, -45.0, 0.0]",
            "home_deg: [0.0, 45.0, -175.0, 0.0, -45.0, 0.0]",
            "home_deg",
        ),
    ];
    // A non-spherical wrist (a4 ≠ 0) is no longer refused: it gets the numerical solver, which
    // reaches poses of its own FK.
    let text = puma_text().replacen("(d: 0.4318,  a: 0.0,", "(d: 0.4318,  a: 0.05,", 1);
    let odd = parse(&text).expect("loads");
    assert_eq!(odd.solver, rpar_core::robot::Solver::Numerical);
    let q = rpar_core::Joints::from([0.3, 0.5, -1.0, 0.4, 0.7, -0.2]);
    let t = odd.fk(&q);
    let sols = odd.ik(&t, &odd.home).expect("reachable");
    for s in &sols {
        let (dp, da) = rpar_core::pose::distance(&odd.fk(&s.q), &t);
        assert!(dp < 1e-9 && da < 1e-9, "{dp:e} {da:e}");
    }
    for (from, to, field) in cases {
        let text = puma_text().replacen(from, to, 1);
        assert_ne!(text, puma_text(), "{from} must occur in the file");
        match parse(&text) {
            Err(e @ RobotError::Invalid { .. }) => {
                assert!(e.to_string().contains(field), "{e} should name {field}");
            }
            other => panic!("{to}: expected Invalid naming {field}, got {other:?}"),
        }
    }
    // Five joints.
    let lines: Vec<&str> = puma_text().lines().collect();
    let j6 = lines
        .iter()
        .position(|l| l.contains("(d: 0.0,     a: 0.0,    alpha_deg: 0.0,"))
        .expect("joint 6");
    let five: String = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != j6 && *i != j6 + 1)
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let msg = parse(&five).expect_err("five joints").to_string();
    assert!(msg.contains("expected 6 revolute joints"), "{msg}");
}

#[test]
fn critical_parts_load_and_bad_frames_are_named() {
    let extra = "    critical: [(name: \"wrist\", frame: 5, shape: Capsule(radius: 0.06, length: 0.1), xyz: (0.0, 0.0, -0.05))],\n)";
    let text = puma_text().trim_end().trim_end_matches(')').to_string() + extra;
    let r = parse(&text).expect("with a critical part");
    assert_eq!(r.critical_parts.len(), 1);
    assert_eq!(r.all_critical_parts()[0].name, "end_effector");
    assert_eq!(r.all_critical_parts()[1].name, "wrist");
    let bad = text.replace("frame: 5", "frame: 9");
    let msg = parse(&bad).expect_err("frame 9").to_string();
    assert!(msg.contains("critical[0].frame"), "{msg}");
    let bad = text.replace("Capsule(radius: 0.06", "Capsule(radius: -0.06");
    assert!(
        parse(&bad)
            .expect_err("negative")
            .to_string()
            .contains("critical[0].shape")
    );
}

/// A DH file's joint torque limits (`effort_nm`) reach the model; the built-in DH robots, whose
/// sources publish none, have none; a URDF's `<limit effort>` does.
#[test]
fn torque_limits_come_from_the_robot_s_data() {
    let text = puma_text().replacen("mass: 17.4", "effort_nm: 97.6, mass: 17.4", 1);
    let r = parse(&text).expect("loads");
    let e = r.effort_limits();
    assert_eq!(e[1], Some(97.6));
    assert!(e.iter().enumerate().all(|(i, v)| i == 1 || v.is_none()));
    let tau = [5.0, 48.8, 100.0, 0.0, 0.0, 0.0];
    assert_eq!(
        r.torque_ratio(&tau),
        Some((0.5, 1)),
        "only joint 2 has a limit"
    );
    assert!(
        RobotModel::load("puma560")
            .expect("puma")
            .torque_ratio(&tau)
            .is_none()
    );
    let ur = RobotModel::load("ur5e").expect("ur5e");
    assert_eq!(
        ur.effort_limits(),
        [150.0, 150.0, 150.0, 28.0, 28.0, 28.0].map(Some).to_vec()
    );
}
