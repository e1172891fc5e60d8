//! The robot plugin headless: the link frames it poses are the core's forward kinematics of
//! the joints it was asked for, the CFV's verdicts are kept on the robot, and the probe stops
//! driving the robot when told.

use bevy::prelude::*;
use rpar_core::validity::Invalid;
use rpar_core::{Joints, RobotModel};
use rpar_robot::{
    DriveByProbe, JointState, ProbeTool, Robot, RobotLink, SetJoints, VolumeCheck, VolumeVerdict,
};
use rpar_schedule::testing::headless;
use rpar_schedule::{Notice, Step};

fn app() -> App {
    let mut app = headless();
    app.init_state::<Step>();
    rpar_robot::add_builtin_robot(&mut app, "irb120").expect("built-in");
    app.insert_resource(ProbeTool::at_tip(&nalgebra::Vector3::new(0.0, 0.0, 0.1)));
    app.update();
    app
}

fn robot(app: &mut App) -> (Entity, RobotModel, Joints) {
    let w = app.world_mut();
    let (e, r, j) = w
        .query::<(Entity, &Robot, &JointState)>()
        .single(w)
        .expect("one robot");
    (e, r.model.clone(), j.q)
}

#[test]
fn link_frames_are_the_cores_forward_kinematics() {
    let mut app = app();
    let q = Joints::from([0.3, -0.4, 0.5, 0.2, -0.6, 1.1]);
    app.world_mut().write_message(SetJoints(q));
    app.update();
    app.update();
    let (_, model, got) = robot(&mut app);
    assert_eq!(got, q);
    let frames = model.fk_frames(&q);
    let w = app.world_mut();
    let mut checked = 0;
    for (link, tf) in w.query::<(&RobotLink, &GlobalTransform)>().iter(w) {
        let f = if link.frame == model.tool_frame() {
            model.fk(&q)
        } else {
            frames.links[link.frame]
        };
        let p = f.translation.vector;
        let t = tf.translation();
        let d = ((f64::from(t.x) - p.x).powi(2)
            + (f64::from(t.y) - p.y).powi(2)
            + (f64::from(t.z) - p.z).powi(2))
        .sqrt();
        assert!(d < 1e-5, "frame {}: {d} m off", link.frame);
        checked += 1;
    }
    assert!(
        checked >= 8,
        "the base, six links and the tool, {checked} checked"
    );
}

#[test]
fn verdicts_are_kept_and_the_probe_drive_follows_the_message() {
    let mut app = app();
    let (e, _, _) = robot(&mut app);
    assert_eq!(app.world().get::<VolumeCheck>(e), Some(&VolumeCheck(None)));
    let why = Invalid::JointLimit {
        joint: 3,
        value: 4.0,
        limit: 3.0,
    };
    app.world_mut().write_message(VolumeVerdict {
        robot: e,
        verdict: Some(Err(why.clone())),
    });
    app.update();
    let check = app.world().get::<VolumeCheck>(e).expect("check");
    assert!(check.outside());
    assert_eq!(check.0, Some(Err(why)));
    assert!(app.world().resource::<ProbeTool>().drive);
    app.world_mut().write_message(DriveByProbe(false));
    app.update();
    assert!(!app.world().resource::<ProbeTool>().drive);
}

/// The registration tool's pairs CSV: loaded pairs are the file's rows, they solve to the mount
/// that made them, Save writes them back row for row, and a bad row is refused with its file
/// and line, the pairs left as they were.
#[test]
fn registration_pairs_load_from_a_csv_solve_and_save_back() {
    use rpar_core::pose::{self, Pose, from_xyz_rpy};
    use rpar_robot::{RegisterCommand, RobotRegistration};
    let mut app = app();
    let (_, model, _) = robot(&mut app);
    let mut flange = model.clone();
    flange.mount = Pose::identity();
    flange.tool = Pose::identity();
    let mount = from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 3f64.to_radians()]);
    let marker = from_xyz_rpy([0.0, 0.01, 0.05], [0.0, 0.0, 0.4]);
    let mut rng = rpar_core::rng::SplitMix64::new(9);
    let header = "q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz";
    let mut text = format!("{header}\n");
    let mut truth = Vec::new();
    let (lo, hi) = model.limits();
    for _ in 0..10 {
        let q = Joints::from_fn(6, |i| lo[i] + (hi[i] - lo[i]) * rng.range(0.25, 0.75));
        let observed = mount * flange.fk(&q) * marker;
        let v = pose::to_xyz_wxyz(&observed);
        let row: Vec<String> = q
            .iter()
            .chain(v.iter())
            .map(|x| format!("{x:.17e}"))
            .collect();
        text.push_str(&row.join(","));
        text.push('\n');
        truth.push((q, observed));
    }
    let dir = std::env::temp_dir().join(format!("rpar-pairs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("pairs.csv");
    std::fs::write(&file, &text).expect("write");
    app.world_mut()
        .write_message(RegisterCommand::Load(file.clone()));
    app.update();
    let reg = app.world().resource::<RobotRegistration>().clone();
    assert!(
        matches!(&reg.message, Some(Notice::Done(m)) if m.starts_with("10 pairs loaded")),
        "{:?}",
        reg.message
    );
    for (p, (q, o)) in reg.pairs.iter().zip(&truth) {
        assert!(p.q.iter().zip(q.iter()).all(|(a, b)| (a - b).abs() < 1e-12));
        let (dt, dr) = pose::distance(&p.observed, o);
        assert!(dt < 1e-12 && dr < 1e-9, "{dt} {dr}");
    }
    app.world_mut().write_message(RegisterCommand::Solve);
    app.update();
    let reg = app.world().resource::<RobotRegistration>().clone();
    let solved = reg.result.expect("solved").expect("a registration");
    let (dt, dr) = pose::distance(&solved.mount, &mount);
    assert!(dt < 1e-6 && dr < 1e-6, "mount {dt} m, {dr} rad off");
    // Saved back: the same rows, read by the core's reader.
    let saved = dir.join("saved.csv");
    app.world_mut()
        .write_message(RegisterCommand::Save(saved.clone()));
    app.update();
    let back_text = std::fs::read_to_string(&saved).expect("saved");
    assert_eq!(back_text.lines().next(), Some(header));
    let back = rpar_core::register::parse_pairs_csv(&back_text, "saved.csv", 6).expect("reads");
    assert_eq!(back.len(), 10);
    for ((_, p), (q, o)) in back.iter().zip(&truth) {
        assert!(p.q.iter().zip(q.iter()).all(|(a, b)| (a - b).abs() < 1e-12));
        assert!(pose::distance(&p.observed, o).0 < 1e-12);
    }
    // Bad rows: joints outside the limits, a short row. Nothing changes.
    let lines: Vec<&str> = text.lines().collect();
    let mut far = lines.clone();
    let wild = far[3].replacen(far[3].split(',').next().expect("q1"), "10.0", 1);
    far[3] = &wild;
    let short = lines[..3].join("\n") + "\n0.1,0.2\n";
    for (name, body, want) in [
        (
            "far.csv",
            far.join("\n"),
            "far.csv:4: the joints are outside",
        ),
        ("short.csv", short, "short.csv:4: expected 13 columns"),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, body).expect("write");
        app.world_mut().write_message(RegisterCommand::Load(p));
        app.update();
        let reg = app.world().resource::<RobotRegistration>();
        assert!(
            matches!(&reg.message, Some(Notice::Failed(m)) if m.contains(want)),
            "{name}: {:?}",
            reg.message
        );
        assert_eq!(reg.pairs.len(), 10, "{name}: the pairs stay");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
