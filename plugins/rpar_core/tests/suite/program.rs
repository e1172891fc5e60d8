//! Robot programs against their languages' documented syntax, checked by small independent
//! readers written from the manuals (ABB RAPID: MODULE/PROC structure, `jointtarget` aggregates
//! of 6 + 6 numbers, `MoveAbsJ ToJointPos [\NoEOffs], Speed [\T], Zone, Tool;`; KUKA KRL:
//! `DEF name( ) … END`, `PTP {A1 …,A6 …} [C_PTP]`), and round trips of the values.

use rpar_core::program::{ProgramError, ProgramPath, to_csv, to_json, to_krl, to_rapid};
use rpar_core::{Joints, RobotModel};

fn path(robot: &RobotModel) -> (Vec<Joints>, Vec<f64>) {
    let a = robot.home;
    let mut b = a;
    b[0] += 0.4;
    b[2] += 0.2;
    let mut c = b;
    c[3] += 0.8;
    c[5] -= 0.5;
    (vec![a, b, c], vec![0.0, 0.8, 1.7])
}

/// Splits `[[a,b,...],[...]]` into two lists of numbers.
fn aggregate(s: &str) -> Vec<Vec<f64>> {
    let inner = s
        .trim()
        .strip_prefix('[')
        .and_then(|x| x.strip_suffix(']'))
        .expect("[ … ]");
    inner
        .split("],[")
        .map(|part| {
            part.trim_matches(|c| c == '[' || c == ']')
                .split(',')
                .map(|v| v.trim().parse::<f64>().expect("number"))
                .collect()
        })
        .collect()
}

fn is_ident(s: &str, max: usize) -> bool {
    !s.is_empty()
        && s.len() <= max
        && s.starts_with(|c: char| c.is_ascii_alphabetic())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Reads a RAPID module: returns the joint targets (deg) in the order `MoveAbsJ` visits them,
/// with each move's `\T` time, panicking on anything outside the grammar.
fn read_rapid(text: &str) -> Vec<([f64; 6], Option<f64>)> {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let name = lines[0].strip_prefix("MODULE ").expect("MODULE name");
    assert!(is_ident(name, 32), "module name {name}");
    assert_eq!(*lines.last().expect("end"), "ENDMODULE");
    let mut targets = std::collections::HashMap::new();
    let mut moves = Vec::new();
    let mut in_proc = false;
    for l in &lines[1..lines.len() - 1] {
        if l.starts_with('!') {
            continue;
        }
        if let Some(rest) = l.strip_prefix("CONST jointtarget ") {
            assert!(!in_proc, "data inside a routine");
            let (id, value) = rest.split_once(":=").expect(":=");
            let id = id.trim();
            assert!(is_ident(id, 32));
            let value = value.trim().strip_suffix(';').expect(";");
            let agg = aggregate(value);
            assert_eq!(agg.len(), 2, "robax and extax");
            assert_eq!(agg[0].len(), 6);
            assert_eq!(agg[1].len(), 6);
            assert!(
                agg[1].iter().all(|v| *v == 9e9),
                "unused external axes are 9E9"
            );
            let mut q = [0.0; 6];
            q.copy_from_slice(&agg[0]);
            targets.insert(id.to_string(), q);
            continue;
        }
        if *l == "PROC main()" {
            in_proc = true;
            continue;
        }
        if *l == "ENDPROC" {
            in_proc = false;
            continue;
        }
        assert!(in_proc, "instruction outside a routine: {l}");
        let args = l
            .strip_prefix("MoveAbsJ ")
            .expect("MoveAbsJ")
            .strip_suffix(';')
            .expect(";");
        let parts: Vec<&str> = args.split(',').map(str::trim).collect();
        assert_eq!(parts.len(), 4, "ToJointPos, Speed, Zone, Tool: {l}");
        let target = parts[0].strip_suffix("\\NoEOffs").unwrap_or(parts[0]);
        let q = *targets.get(target).expect("declared target");
        let (speed, time) = match parts[1].split_once("\\T:=") {
            Some((s, t)) => (s, Some(t.parse::<f64>().expect("time"))),
            None => (parts[1], None),
        };
        assert!(
            speed.starts_with('v') && speed[1..].parse::<u32>().is_ok(),
            "speeddata {speed}"
        );
        assert!(
            parts[2] == "fine"
                || (parts[2].starts_with('z') && parts[2][1..].parse::<u32>().is_ok())
        );
        assert_eq!(parts[3], "tool0");
        moves.push((q, time));
    }
    assert!(!in_proc, "ENDPROC missing");
    moves
}

/// Reads a KRL `.src`: the PTP axis values (deg) and the last move's approximation flag.
fn read_krl(src: &str) -> (Vec<[f64; 6]>, bool) {
    let lines: Vec<&str> = src
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let mut i = 0;
    if lines[0].starts_with("&ACCESS") {
        i = 1;
    }
    let def = lines[i].strip_prefix("DEF ").expect("DEF");
    let name = def
        .strip_suffix("( )")
        .or_else(|| def.strip_suffix("()"))
        .expect("()");
    assert!(is_ident(name, 24), "{name}");
    assert_eq!(*lines.last().expect("END"), "END");
    let mut points = Vec::new();
    let mut last_approx = false;
    for l in &lines[i + 1..lines.len() - 1] {
        if l.starts_with(';') {
            continue;
        }
        if let Some(rest) = l.strip_prefix("PTP ") {
            let (agg, tail) = rest.split_once('}').expect("}");
            let agg = agg.strip_prefix('{').expect("{");
            let mut q = [f64::NAN; 6];
            for item in agg.split(',') {
                let (k, v) = item.trim().split_once(' ').expect("axis value");
                let j: usize = k.strip_prefix('A').expect("A1..A6").parse().expect("axis");
                assert!((1..=6).contains(&j));
                q[j - 1] = v.parse().expect("value");
            }
            assert!(q.iter().all(|v| v.is_finite()), "all six axes");
            last_approx = match tail.trim() {
                "" => false,
                "C_PTP" => true,
                t => panic!("unknown approximation {t}"),
            };
            points.push(q);
            continue;
        }
        if let Some(v) = l
            .strip_prefix("BAS (#VEL_PTP,")
            .and_then(|x| x.strip_suffix(" )"))
        {
            let pct: u32 = v.parse().expect("percent");
            assert!((1..=100).contains(&pct));
            continue;
        }
        assert!(
            l.starts_with("BAS (#INITMOV") || l.starts_with("$APO.CPTP = "),
            "unexpected line {l}"
        );
    }
    (points, last_approx)
}

#[test]
fn rapid_modules_follow_the_grammar_and_round_trip_the_joints() {
    for name in ["irb120", "puma560", "kr6r900"] {
        let r = RobotModel::load(name).expect("robot");
        let (w, t) = path(&r);
        let p = ProgramPath {
            name: "path 1",
            robot: &r,
            waypoints: &w,
            times: &t,
            comment: "test",
            stops: &[],
            blends: &[],
        };
        let moves = read_rapid(&to_rapid(&p).expect("rapid"));
        assert_eq!(moves.len(), w.len());
        for (i, ((q, time), expect)) in moves.iter().zip(&w).enumerate() {
            for j in 0..6 {
                assert!((q[j] - expect[j].to_degrees()).abs() < 1e-4);
            }
            match (i, time) {
                (0, None) => {}
                (i, Some(dt)) => assert!((dt - (t[i] - t[i - 1])).abs() < 1e-4),
                other => panic!("{other:?}"),
            }
        }
    }
}

#[test]
fn krl_programs_follow_the_grammar_and_round_trip_the_joints() {
    let r = RobotModel::load("kr6r900").expect("robot");
    let (w, t) = path(&r);
    let p = ProgramPath {
        name: "pick-and-place",
        robot: &r,
        waypoints: &w,
        times: &t,
        comment: "",
        stops: &[],
        blends: &[],
    };
    let (src, dat) = to_krl(&p).expect("krl");
    let (points, last_approx) = read_krl(&src);
    assert!(!last_approx, "the last point is reached exactly");
    assert_eq!(points.len(), w.len());
    for (q, e) in points.iter().zip(&w) {
        for j in 0..6 {
            assert!((q[j] - e[j].to_degrees()).abs() < 1e-4);
        }
    }
    assert!(dat.lines().any(|l| l.trim_start().starts_with("DEFDAT ")));
    assert_eq!(
        dat.lines().map(str::trim).rfind(|l| !l.is_empty()),
        Some("ENDDAT")
    );
}

#[test]
fn csv_and_json_round_trip() {
    let r = RobotModel::load("puma560").expect("robot");
    let (w, t) = path(&r);
    let p = ProgramPath {
        name: "p",
        robot: &r,
        waypoints: &w,
        times: &t,
        comment: "c",
        stops: &[],
        blends: &[],
    };
    let csv = to_csv(&p).expect("csv");
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("num")).collect())
        .collect();
    assert_eq!(rows.len(), 3);
    for (row, (ti, q)) in rows.iter().zip(t.iter().zip(&w)) {
        assert!((row[0] - ti).abs() < 1e-6);
        for j in 0..6 {
            assert!((row[j + 1] - q[j]).abs() < 1e-8);
        }
    }
    let json: serde_json::Value = serde_json::from_str(&to_json(&p).expect("json")).expect("parse");
    assert_eq!(json["waypoints"].as_array().expect("array").len(), 3);
    assert_eq!(json["robot"], "puma560");
}

#[test]
fn paths_past_the_limits_or_badly_timed_are_refused() {
    let r = RobotModel::load("irb120").expect("robot");
    let (mut w, t) = path(&r);
    let p = ProgramPath {
        name: "p",
        robot: &r,
        waypoints: &w,
        times: &[0.0, 0.5, 0.5],
        comment: "",
        stops: &[],
        blends: &[],
    };
    assert_eq!(to_rapid(&p), Err(ProgramError::Times { index: 2 }));
    w[1][4] = 3.0;
    let p = ProgramPath {
        name: "p",
        robot: &r,
        waypoints: &w,
        times: &t,
        comment: "",
        stops: &[],
        blends: &[],
    };
    assert!(matches!(
        to_krl(&p),
        Err(ProgramError::Limits {
            index: 1,
            joint: 5,
            ..
        })
    ));
}
