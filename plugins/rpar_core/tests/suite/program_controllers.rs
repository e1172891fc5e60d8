//! URScript, ROS 2 / MoveIt YAML and Fanuc TP programs, each read back by a small reader written
//! from the vendor's documentation (not from the writer):
//! - URScript manual: `def name(): … end`; `movej(q, a=1.4, v=1.05, t=0, r=0)` moves the
//!   leading axis (the one that travels farthest) on a trapezoid of acceleration `a` and top
//!   speed `v`; `servoj(q, a, v, t=0.002, lookahead_time, gain)` holds `q` for `t` seconds;
//!   comments start with `#`.
//! - `trajectory_msgs/msg/JointTrajectory`: `header`, `joint_names` (string[]), `points`
//!   (`JointTrajectoryPoint`: `positions`, `velocities`, `accelerations`, `effort` (float64[]),
//!   `time_from_start` (`builtin_interfaces/Duration`: `int32 sec`, `uint32 nanosec`)), and
//!   `moveit_msgs/msg/RobotTrajectory`: `joint_trajectory`, `multi_dof_joint_trajectory`.
//! - Fanuc TP ASCII (`.ls`): `/PROG name`, `/ATTR` (`LINE_COUNT` = lines of `/MN`), `/MN` of
//!   numbered lines `J P[i] <speed><unit> <FINE|CNTn> ;`, `/POS` of `P[i]{ GP1: UF : u, UT : t,
//!   J1= v deg, … J6= v deg };`, `/END`.
//!
//! Round trips: joints to 1e-6 rad (1e-4° where the format writes degrees), times to 1 ms,
//! blends zero exactly at the start, the intermediate goals and the goal.

use nalgebra::Vector3;
use rpar_core::cfv::{Cfv, Sphere};
use rpar_core::program::blend::blend_radii;
use rpar_core::program::{Format, ProgramError, ProgramOptions, ProgramPath, UrMotion};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{Joints, RobotModel};
use yaml_rust2::{Yaml, YamlLoader};

/// A five-waypoint path of the `ur5e` with an intermediate goal at waypoint 2, timed under the
/// robot's limits at 60 % speed.
fn ur_path(robot: &RobotModel) -> (Vec<Joints>, Vec<f64>) {
    let h = robot.home;
    let step = |d: [f64; 6]| {
        let mut q = h;
        for j in 0..6 {
            q[j] += d[j];
        }
        q
    };
    let w = vec![
        h,
        step([0.3, 0.2, -0.3, 0.1, 0.0, 0.2]),
        step([0.6, 0.1, -0.5, 0.3, 0.2, 0.5]),
        step([0.9, 0.3, -0.2, 0.1, 0.4, 0.1]),
        step([1.1, 0.0, 0.1, -0.2, 0.3, -0.3]),
    ];
    let timed = rpar_core::plan::time_parameterise(robot, &w, 0.01, 0.6);
    (w, timed.waypoint_times)
}

fn roomy(robot: &RobotModel) -> Cfv {
    let _ = robot;
    Cfv::from_spheres(vec![Sphere {
        center: Vector3::zeros(),
        radius: 3.0,
        stroke: 0,
    }])
}

// ---------------------------------------------------------------------------------------------
// URScript

#[derive(Debug)]
enum UrLine {
    Movej { q: Vec<f64>, a: f64, v: f64, r: f64 },
    Servoj { q: Vec<f64>, t: f64 },
    Sleep,
    Stopj,
}

/// Splits `f(args)` into its positional list `[…]` and `key=value` arguments.
fn call(line: &str, f: &str) -> Option<(Vec<f64>, Vec<(String, f64)>)> {
    let inner = line.strip_prefix(f)?.strip_prefix('(')?.strip_suffix(')')?;
    let (list, rest) = if let Some(body) = inner.strip_prefix('[') {
        let (l, r) = body.split_once(']').expect("]");
        (
            l.split(',')
                .map(|x| x.trim().parse::<f64>().expect("joint value"))
                .collect(),
            r,
        )
    } else {
        (Vec::new(), inner)
    };
    let mut kw = Vec::new();
    for (k, item) in rest
        .split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .enumerate()
    {
        match item.split_once('=') {
            Some((key, v)) => kw.push((key.trim().to_string(), v.trim().parse().expect("number"))),
            None => kw.push((format!("#{k}"), item.parse().expect("number"))),
        }
    }
    Some((list, kw))
}

fn kw(args: &[(String, f64)], key: &str, default: f64) -> f64 {
    args.iter()
        .find(|(k, _)| k == key)
        .map_or(default, |(_, v)| *v)
}

fn read_urscript(text: &str) -> Vec<UrLine> {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    let def = lines[0].strip_prefix("def ").expect("def");
    let name = def.strip_suffix("():").expect("():");
    assert!(
        name.starts_with(|c: char| c.is_ascii_alphabetic())
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'),
        "{name}"
    );
    assert_eq!(*lines.last().expect("end"), "end");
    lines[1..lines.len() - 1]
        .iter()
        .map(|l| {
            if let Some((q, args)) = call(l, "movej") {
                assert_eq!(q.len(), 6, "six joints: {l}");
                UrLine::Movej {
                    q,
                    a: kw(&args, "a", 1.4),
                    v: kw(&args, "v", 1.05),
                    r: kw(&args, "r", 0.0),
                }
            } else if let Some((q, args)) = call(l, "servoj") {
                assert_eq!(q.len(), 6);
                UrLine::Servoj {
                    q,
                    t: kw(&args, "t", 0.002),
                }
            } else if call(l, "sleep").is_some() {
                UrLine::Sleep
            } else if call(l, "stopj").is_some() {
                UrLine::Stopj
            } else {
                panic!("not in the reader's URScript: {l}")
            }
        })
        .collect()
}

/// The time of a `movej` from `from` to `to` with the leading axis's `a` and `v`.
fn movej_time(from: &[f64], to: &[f64], a: f64, v: f64) -> f64 {
    let d = from
        .iter()
        .zip(to)
        .map(|(x, y)| (y - x).abs())
        .fold(0.0, f64::max);
    if v * v / a >= d {
        2.0 * (d / a).sqrt()
    } else {
        v / a + d / v
    }
}

#[test]
fn urscript_movej_round_trips_joints_times_and_blends() {
    let robot = RobotModel::load("ur5e").expect("ur5e");
    let (w, t) = ur_path(&robot);
    let cfv = roomy(&robot);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let stops = [2usize];
    let blends = blend_radii(&v, &w, &stops, 0.02);
    assert!(blends[1] > 0.0 && blends[3] > 0.0, "{blends:?}");
    let p = ProgramPath {
        name: "pick place",
        robot: &robot,
        waypoints: &w,
        times: &t,
        comment: "test",
        stops: &stops,
        blends: &blends,
    };
    let text = Format::UrScript
        .render(&p, &ProgramOptions::default())
        .expect("urscript")
        .remove(0)
        .1;
    let moves = read_urscript(&text);
    assert_eq!(moves.len(), w.len());
    let mut prev: Option<Vec<f64>> = None;
    for (i, m) in moves.iter().enumerate() {
        let UrLine::Movej { q, a, v, r } = m else {
            panic!("{m:?}")
        };
        for j in 0..6 {
            assert!((q[j] - w[i][j]).abs() < 1e-6);
        }
        if let Some(from) = &prev {
            let dt = movej_time(from, q, *a, *v);
            assert!(
                (dt - (t[i] - t[i - 1])).abs() < 1e-3,
                "move {i}: {dt} s against {} s",
                t[i] - t[i - 1]
            );
        }
        match i {
            0 | 2 | 4 => assert_eq!(*r, 0.0, "a stop at waypoint {i}"),
            _ => assert!((r - blends[i]).abs() < 1e-6 && *r > 0.0),
        }
        prev = Some(q.clone());
    }
}

#[test]
fn urscript_servoj_streams_the_timed_path_at_500_hz() {
    let robot = RobotModel::load("ur5e").expect("ur5e");
    let (w, t) = ur_path(&robot);
    let p = ProgramPath {
        name: "seam",
        robot: &robot,
        waypoints: &w,
        times: &t,
        comment: "",
        stops: &[],
        blends: &[],
    };
    let options = ProgramOptions {
        ur_motion: UrMotion::Servoj,
        ..ProgramOptions::default()
    };
    let text = Format::UrScript
        .render(&p, &options)
        .expect("urscript")
        .remove(0)
        .1;
    let lines = read_urscript(&text);
    assert!(matches!(lines[0], UrLine::Movej { .. }));
    assert!(matches!(lines.last(), Some(UrLine::Stopj)));
    let mut clock = 0.0;
    let mut stream = Vec::new();
    for l in &lines[1..lines.len() - 1] {
        let UrLine::Servoj { q, t: dt } = l else {
            panic!("{l:?}")
        };
        assert!((dt - 0.002).abs() < 1e-12, "500 Hz");
        clock += dt;
        stream.push((clock, q.clone()));
    }
    let total = *t.last().expect("t");
    assert!((clock - total).abs() < 2e-3, "{clock} against {total}");
    // The stream passes through every waypoint (at rest there) and ends on the goal.
    for (i, wq) in w.iter().enumerate().skip(1) {
        let (_, q) = stream
            .iter()
            .min_by(|a, b| (a.0 - t[i]).abs().total_cmp(&(b.0 - t[i]).abs()))
            .expect("sample");
        for j in 0..6 {
            assert!((q[j] - wq[j]).abs() < 1e-4, "waypoint {i} joint {j}");
        }
    }
    let last = &stream.last().expect("last").1;
    for j in 0..6 {
        assert!((last[j] - w[4][j]).abs() < 1e-9);
    }
    // No step is faster than the robot's joint speeds.
    let vmax = robot.vmax();
    for pair in stream.windows(2) {
        for j in 0..6 {
            let speed = (pair[1].1[j] - pair[0].1[j]).abs() / 0.002;
            assert!(speed <= vmax[j] * 1.0001, "joint {j} at {speed} rad/s");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// ROS 2

fn floats(y: &Yaml) -> Vec<f64> {
    y.as_vec()
        .expect("float64[]")
        .iter()
        .map(|v| v.as_f64().expect("float64"))
        .collect()
}

/// Reads a `JointTrajectory` per the message definition: joint names and `(t, positions,
/// velocities, accelerations)` per point.
fn read_joint_trajectory(doc: &Yaml) -> (Vec<String>, Vec<(f64, Vec<f64>, Vec<f64>, Vec<f64>)>) {
    let header = &doc["header"];
    assert!(header["stamp"]["sec"].as_i64().is_some());
    assert!(header["stamp"]["nanosec"].as_i64().is_some());
    assert!(header["frame_id"].as_str().is_some());
    let names: Vec<String> = doc["joint_names"]
        .as_vec()
        .expect("string[]")
        .iter()
        .map(|n| n.as_str().expect("string").to_string())
        .collect();
    let points = doc["points"]
        .as_vec()
        .expect("JointTrajectoryPoint[]")
        .iter()
        .map(|pt| {
            let tfs = &pt["time_from_start"];
            let sec = tfs["sec"].as_i64().expect("int32 sec");
            let nanosec = tfs["nanosec"].as_i64().expect("uint32 nanosec");
            assert!((0..1_000_000_000).contains(&nanosec));
            assert!(pt["effort"].as_vec().is_some(), "effort float64[]");
            let (p, v, a) = (
                floats(&pt["positions"]),
                floats(&pt["velocities"]),
                floats(&pt["accelerations"]),
            );
            assert_eq!(p.len(), names.len());
            assert_eq!(v.len(), names.len());
            assert_eq!(a.len(), names.len());
            (sec as f64 + nanosec as f64 * 1e-9, p, v, a)
        })
        .collect();
    (names, points)
}

fn check_trajectory(
    robot: &RobotModel,
    w: &[Joints],
    t: &[f64],
    names: &[String],
    points: &[(f64, Vec<f64>, Vec<f64>, Vec<f64>)],
) {
    assert_eq!(names, robot.joint_names().as_slice());
    for pair in points.windows(2) {
        assert!(pair[1].0 > pair[0].0, "time_from_start increases");
    }
    // Every waypoint is a point, at its time.
    for (i, wq) in w.iter().enumerate() {
        let pt = points
            .iter()
            .find(|p| (p.0 - t[i]).abs() < 1e-3)
            .unwrap_or_else(|| panic!("no point at waypoint {i}'s {} s", t[i]));
        for j in 0..wq.len() {
            assert!((pt.1[j] - wq[j]).abs() < 1e-6);
            assert!(pt.2[j].abs() < 1e-9, "at rest at a waypoint");
        }
    }
    // Velocities and accelerations agree with the positions' central differences.
    let amax = robot.amax();
    for k in 1..points.len() - 1 {
        let (a, b, c) = (&points[k - 1], &points[k], &points[k + 1]);
        for j in 0..names.len() {
            let fd = (c.1[j] - a.1[j]) / (c.0 - a.0);
            // A ramp's corner within the stencil bends the difference by at most a·h.
            let h = c.0 - a.0;
            assert!(
                (fd - b.2[j]).abs() <= amax[j] * h + 1e-6,
                "point {k} joint {j}: velocity {} against {fd}",
                b.2[j]
            );
            assert!(
                b.3[j].abs() <= amax[j] * 1.0001,
                "acceleration inside the limits"
            );
        }
    }
}

#[test]
fn ros2_joint_trajectory_loads_as_the_message_and_round_trips() {
    for name in ["ur5e", "panda"] {
        let robot = RobotModel::load(name).expect("robot");
        let w: Vec<Joints> = if name == "panda" {
            let mut b = robot.home;
            b[0] += 0.5;
            b[3] += 0.4;
            b[6] -= 0.6;
            vec![robot.home, b]
        } else {
            ur_path(&robot).0
        };
        let t = rpar_core::plan::time_parameterise(&robot, &w, 0.01, 1.0).waypoint_times;
        let p = ProgramPath {
            name: "p",
            robot: &robot,
            waypoints: &w,
            times: &t,
            comment: "ros",
            stops: &[],
            blends: &[],
        };
        let text = Format::Ros2
            .render(&p, &ProgramOptions::default())
            .expect("ros2")
            .remove(0)
            .1;
        let docs = YamlLoader::load_from_str(&text).expect("YAML");
        assert_eq!(docs.len(), 1);
        let (names, points) = read_joint_trajectory(&docs[0]);
        check_trajectory(&robot, &w, &t, &names, &points);
        // The same text is the `trajectory` of a FollowJointTrajectory goal.
        let body: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with('#'))
            .collect::<Vec<_>>()
            .join("\n");
        let goal = YamlLoader::load_from_str(&format!("{{trajectory: {body}}}")).expect("goal");
        assert_eq!(
            read_joint_trajectory(&goal[0]["trajectory"]).1.len(),
            points.len()
        );

        let text = Format::MoveIt
            .render(&p, &ProgramOptions::default())
            .expect("moveit")
            .remove(0)
            .1;
        let docs = YamlLoader::load_from_str(&text).expect("YAML");
        let (names, points) = read_joint_trajectory(&docs[0]["joint_trajectory"]);
        check_trajectory(&robot, &w, &t, &names, &points);
        let multi = &docs[0]["multi_dof_joint_trajectory"];
        assert!(multi["points"].as_vec().is_some_and(Vec::is_empty));
    }
}

// ---------------------------------------------------------------------------------------------
// Fanuc

struct LsMove {
    point: usize,
    seconds: Option<f64>,
    cnt: Option<u32>,
}

/// Reads a Fanuc `.ls`: the joint moves of `/MN` and the joint positions (deg) of `/POS`.
fn read_ls(text: &str) -> (Vec<LsMove>, Vec<[f64; 6]>) {
    let lines: Vec<&str> = text.lines().collect();
    let name = lines[0].strip_prefix("/PROG").expect("/PROG").trim();
    assert!(
        !name.is_empty()
            && name.len() <= 8
            && name.starts_with(|c: char| c.is_ascii_uppercase())
            && name
                .chars()
                .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_'),
        "{name}"
    );
    assert_eq!(lines.last().map(|l| l.trim()), Some("/END"));
    let section = |tag: &str| lines.iter().position(|l| l.trim() == tag).expect(tag);
    let (attr, mn, pos) = (section("/ATTR"), section("/MN"), section("/POS"));
    assert!(attr < mn && mn < pos);
    let line_count: usize = lines[attr..mn]
        .iter()
        .find_map(|l| l.trim().strip_prefix("LINE_COUNT"))
        .and_then(|v| v.trim().trim_start_matches('=').trim().strip_suffix(';'))
        .and_then(|v| v.trim().parse().ok())
        .expect("LINE_COUNT");
    assert_eq!(line_count, pos - mn - 1, "LINE_COUNT is the /MN line count");
    let mut moves = Vec::new();
    for (k, l) in lines[mn + 1..pos].iter().enumerate() {
        let (num, body) = l.split_once(':').expect("numbered line");
        assert_eq!(num.trim().parse::<usize>().expect("line number"), k + 1);
        let body = body.trim().strip_suffix(';').expect(";").trim();
        if body.starts_with('!') {
            continue;
        }
        let parts: Vec<&str> = body.split_whitespace().collect();
        assert_eq!(parts.len(), 4, "J P[i] speed termination: {body}");
        assert_eq!(parts[0], "J");
        let point: usize = parts[1]
            .strip_prefix("P[")
            .and_then(|x| x.strip_suffix(']'))
            .and_then(|x| x.parse().ok())
            .expect("P[i]");
        let seconds = if let Some(ms) = parts[2].strip_suffix("msec") {
            Some(ms.parse::<f64>().expect("msec") * 1e-3)
        } else if let Some(s) = parts[2].strip_suffix("sec") {
            Some(s.parse::<f64>().expect("sec"))
        } else {
            let pct: u32 = parts[2]
                .strip_suffix('%')
                .expect("%")
                .parse()
                .expect("percent");
            assert!((1..=100).contains(&pct));
            None
        };
        let cnt = match parts[3] {
            "FINE" => None,
            c => {
                let v: u32 = c.strip_prefix("CNT").expect("CNT").parse().expect("CNT n");
                assert!(v <= 100);
                Some(v)
            }
        };
        moves.push(LsMove {
            point,
            seconds,
            cnt,
        });
    }
    let mut positions = Vec::new();
    let mut i = pos + 1;
    while lines[i].trim() != "/END" {
        let id: usize = lines[i]
            .trim()
            .strip_prefix("P[")
            .and_then(|x| x.strip_suffix("]{"))
            .and_then(|x| x.parse().ok())
            .expect("P[i]{");
        assert_eq!(id, positions.len() + 1);
        assert_eq!(lines[i + 1].trim(), "GP1:");
        let frames = lines[i + 2].trim().replace(' ', "");
        assert!(
            frames.starts_with("UF:") && frames.contains(",UT:"),
            "{frames}"
        );
        let mut q = [f64::NAN; 6];
        for l in &lines[i + 3..i + 5] {
            for item in l.split(',').map(str::trim).filter(|x| !x.is_empty()) {
                let (k, v) = item.split_once('=').expect("Jn=");
                let j: usize = k
                    .trim()
                    .strip_prefix('J')
                    .expect("J")
                    .parse()
                    .expect("axis");
                let v = v.trim().strip_suffix("deg").expect("deg").trim();
                q[j - 1] = v.parse().expect("value");
            }
        }
        assert!(q.iter().all(|v| v.is_finite()));
        assert_eq!(lines[i + 5].trim(), "};");
        positions.push(q);
        i += 6;
    }
    (moves, positions)
}

#[test]
fn fanuc_ls_round_trips_joints_times_and_terminations() {
    let robot = RobotModel::load("ur5e").expect("a six-axis arm");
    let (w, t) = ur_path(&robot);
    let cfv = roomy(&robot);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let stops = [2usize];
    let blends = blend_radii(&v, &w, &stops, 0.02);
    let p = ProgramPath {
        name: "weld_seam_4",
        robot: &robot,
        waypoints: &w,
        times: &t,
        comment: "",
        stops: &stops,
        blends: &blends,
    };
    let text = Format::Fanuc
        .render(&p, &ProgramOptions::default())
        .expect("ls")
        .remove(0)
        .1;
    let (moves, positions) = read_ls(&text);
    assert_eq!(moves.len(), w.len());
    assert_eq!(positions.len(), w.len());
    for (i, m) in moves.iter().enumerate() {
        assert_eq!(m.point, i + 1);
        let q = positions[m.point - 1];
        for j in 0..6 {
            assert!((q[j] - w[i][j].to_degrees()).abs() < 1e-4);
        }
        if i > 0 {
            let s = m.seconds.expect("a timed move");
            assert!((s - (t[i] - t[i - 1])).abs() <= 1e-3);
        }
        assert_eq!(m.cnt.is_none(), matches!(i, 0 | 2 | 4), "FINE at the stops");
    }
}

// ---------------------------------------------------------------------------------------------
// Blends and refusals

#[test]
fn blends_are_zero_at_stops_and_stay_inside_the_cfv() {
    let (robot, a, b, cfv) = rpar_core::scenario::reference_task().expect("task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let plan = rpar_core::plan::plan_task(
        &robot,
        &v,
        &[a, b],
        &rpar_core::plan::TaskSettings::default(),
        &rpar_core::job::JobControl::none(),
    )
    .expect("plan");
    let stops = plan.stops();
    assert_eq!(stops, vec![0, plan.waypoints.len() - 1]);
    let w = &plan.waypoints;
    let radii = blend_radii(&v, w, &stops, 0.05);
    assert_eq!(radii[0], 0.0);
    assert_eq!(radii[w.len() - 1], 0.0);
    assert!(radii.iter().any(|r| *r > 0.0));
    assert_blends_valid(&v, w, &radii);
}

/// Oracle: every blend's parabola, densely sampled, is valid; its ends are where the tool is
/// the radius away from the waypoint (found by stepping, not bisection).
fn assert_blends_valid(v: &Validator, w: &[Joints], radii: &[f64]) {
    let robot = v.robot();
    for (i, &r) in radii.iter().enumerate() {
        if r == 0.0 {
            continue;
        }
        let p = robot.fk(&w[i]).translation.vector;
        let find = |to: &Joints| {
            let mut s = 0.0;
            while (robot.fk(&(w[i] + (to - w[i]) * s)).translation.vector - p).norm() < r {
                s += 1e-4;
            }
            w[i] + (to - w[i]) * s
        };
        let (qa, qb) = (find(&w[i - 1]), find(&w[i + 1]));
        for k in 0..=200 {
            let u = k as f64 / 200.0;
            let q = qa * ((1.0 - u) * (1.0 - u)) + w[i] * (2.0 * u * (1.0 - u)) + qb * (u * u);
            assert!(v.check(&q).is_ok(), "blend {i} at u = {u}");
        }
    }
}

#[test]
fn a_corner_painted_tight_gets_a_smaller_blend_than_its_moves_allow() {
    // Two joint moves whose tool sweeps are painted with spheres just wider than the tool: the
    // straight moves are valid, but cutting the corner far would leave the paint.
    let robot = RobotModel::load("puma560").expect("puma");
    let a = Joints::from([-0.4, 0.7, -2.3, 0.0, -0.5, 0.0]);
    let b = Joints::from([0.8, 0.7, -2.3, 0.0, -0.5, 0.0]);
    let c = Joints::from([0.8, 0.0, -1.3, 0.0, -0.5, 0.0]);
    let mut spheres = Vec::new();
    for (from, to) in [(a, b), (b, c)] {
        for k in 0..=400 {
            let q = from + (to - from) * (k as f64 / 400.0);
            spheres.push(Sphere {
                center: rpar_core::scenario::end_effector_centre(&robot, &q),
                radius: 0.1,
                stroke: 1,
            });
        }
    }
    let cfv = Cfv::from_spheres(spheres);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let w = [a, b, c];
    assert!(v.check_segment(&a, &b).is_ok() && v.check_segment(&b, &c).is_ok());
    let tool: Vec<_> = w.iter().map(|q| robot.fk(q).translation.vector).collect();
    let travel = 0.5 * (tool[1] - tool[0]).norm().min((tool[2] - tool[1]).norm());
    let radii = blend_radii(&v, &w, &[], 0.2);
    assert!(
        radii[1] < travel.min(0.2) - 1e-9,
        "{radii:?} against {travel}"
    );
    assert!(radii[1] > 0.0, "a smaller blend still fits");
    assert_blends_valid(&v, &w, &radii);
    // In a roomy CFV the same corner takes the whole radius its moves allow.
    let cfv = roomy(&robot);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let radii = blend_radii(&v, &w, &[], 0.2);
    assert!((radii[1] - travel.min(0.2)).abs() < 1e-12, "{radii:?}");
}

#[test]
fn formats_refuse_what_they_cannot_express_and_each_robot_gets_its_own() {
    let panda = RobotModel::load("panda").expect("panda");
    let w = vec![panda.home, panda.home];
    let p = ProgramPath {
        name: "p",
        robot: &panda,
        waypoints: &w,
        times: &[0.0, 1.0],
        comment: "",
        stops: &[],
        blends: &[],
    };
    for f in [Format::Rapid, Format::Krl, Format::UrScript, Format::Fanuc] {
        match f.render(&p, &ProgramOptions::default()) {
            Err(ProgramError::Unsupported { reason, .. }) => {
                assert!(reason.contains("7 joints"), "{reason}");
            }
            other => panic!("{f:?}: {other:?}"),
        }
    }
    assert!(Format::Ros2.render(&p, &ProgramOptions::default()).is_ok());
    let names = |r: &str| -> Vec<&str> {
        Format::for_robot(&RobotModel::load(r).expect("robot"))
            .into_iter()
            .map(Format::name)
            .collect()
    };
    assert_eq!(names("ur5e"), ["csv", "json", "urscript", "ros2", "moveit"]);
    assert_eq!(names("irb120"), ["csv", "json", "rapid", "ros2", "moveit"]);
    assert_eq!(names("kr6r900"), ["csv", "json", "krl", "ros2", "moveit"]);
    assert_eq!(names("panda"), ["csv", "json", "ros2", "moveit"]);
    assert_eq!(
        names("puma560"),
        [
            "csv", "json", "rapid", "krl", "urscript", "ros2", "moveit", "fanuc"
        ]
    );
    // A stop past the end and blends of the wrong length are refused.
    let ur = RobotModel::load("ur5e").expect("ur5e");
    let (w, t) = ur_path(&ur);
    let bad = ProgramPath {
        name: "p",
        robot: &ur,
        waypoints: &w,
        times: &t,
        comment: "",
        stops: &[9],
        blends: &[],
    };
    assert!(matches!(
        Format::UrScript.render(&bad, &ProgramOptions::default()),
        Err(ProgramError::Stop { index: 9, .. })
    ));
    let bad = ProgramPath {
        stops: &[],
        blends: &[0.01],
        ..bad
    };
    assert!(matches!(
        Format::Fanuc.render(&bad, &ProgramOptions::default()),
        Err(ProgramError::Blends { .. })
    ));
}
