//! Robot programs for a planned path, for transfer to a controller: a generic CSV and JSON, ABB
//! RAPID (a module of `MoveAbsJ` joint moves, each timed with `\T`), and KUKA KRL (a `.src` of
//! `PTP` axis moves with `BAS(#VEL_PTP, …)` speeds, and its `.dat`). Joint values are the robot
//! file's joint coordinates in degrees; for the built-in ABB and KUKA models these follow the
//! makers' zero positions.

use std::fmt::Write as _;

use serde::Serialize;

use crate::robot::{Joints, RobotModel};

/// A path as waypoints with the time at which each is reached.
#[derive(Clone, Debug, PartialEq)]
pub struct ProgramPath<'a> {
    /// Name of the path (made a valid identifier in each language).
    pub name: &'a str,
    /// The robot it is for.
    pub robot: &'a RobotModel,
    /// Waypoints (rad).
    pub waypoints: &'a [Joints],
    /// Arrival time of each waypoint (s), starting at 0.
    pub times: &'a [f64],
    /// A line of provenance (scene, planner).
    pub comment: &'a str,
}

/// Why a program cannot be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProgramError {
    /// Waypoints and times differ in number, or there is no waypoint.
    #[error(
        "a program needs at least one waypoint and one time per waypoint ({waypoints} waypoints, {times} times)"
    )]
    Shape {
        /// Waypoints given.
        waypoints: usize,
        /// Times given.
        times: usize,
    },
    /// Times must start at 0 and increase.
    #[error("waypoint times must start at 0 and increase (waypoint {index})")]
    Times {
        /// The first bad waypoint.
        index: usize,
    },
    /// The format cannot express this robot (RAPID's `jointtarget` and KRL's `E6AXIS` hold six
    /// revolute robot axes here).
    #[error("{format} cannot express {robot}: {reason}")]
    Unsupported {
        /// The format.
        format: &'static str,
        /// The robot.
        robot: String,
        /// Why.
        reason: String,
    },
    /// A waypoint is outside the robot's joint limits.
    #[error("waypoint {index}: joint {joint} is {excess_deg:.2}° past the limits of {robot}")]
    Limits {
        /// Waypoint index.
        index: usize,
        /// 1-based joint.
        joint: usize,
        /// By how much (degrees).
        excess_deg: f64,
        /// The robot.
        robot: String,
    },
}

impl ProgramPath<'_> {
    /// Checks the path before writing.
    pub fn check(&self) -> Result<(), ProgramError> {
        if self.waypoints.is_empty() || self.waypoints.len() != self.times.len() {
            return Err(ProgramError::Shape {
                waypoints: self.waypoints.len(),
                times: self.times.len(),
            });
        }
        if self.times[0].abs() > 1e-12 {
            return Err(ProgramError::Times { index: 0 });
        }
        for i in 1..self.times.len() {
            if self.times[i].partial_cmp(&self.times[i - 1]) != Some(std::cmp::Ordering::Greater) {
                return Err(ProgramError::Times { index: i });
            }
        }
        for (index, q) in self.waypoints.iter().enumerate() {
            if q.len() != self.robot.dof() {
                return Err(ProgramError::Shape {
                    waypoints: self.waypoints.len(),
                    times: self.times.len(),
                });
            }
            if let Some(&(j, v)) = self.robot.limit_violations(q).first() {
                return Err(ProgramError::Limits {
                    index,
                    joint: j + 1,
                    excess_deg: v.to_degrees(),
                    robot: self.robot.name.clone(),
                });
            }
        }
        Ok(())
    }
}

impl ProgramPath<'_> {
    /// Refuses robots a six-axis vendor format cannot express.
    pub fn six_revolute(&self, format: &'static str) -> Result<(), ProgramError> {
        let r = self.robot;
        let reason = if r.dof() != 6 {
            format!("it has {} joints; the format holds six robot axes", r.dof())
        } else if !r.all_revolute() {
            "it has a prismatic joint; the format holds six rotary axes".to_string()
        } else {
            return Ok(());
        };
        Err(ProgramError::Unsupported {
            format,
            robot: r.name.clone(),
            reason,
        })
    }
}

/// `name` as an identifier: ASCII letters, digits and `_`, starting with a letter, at most `max`
/// characters.
pub fn identifier(name: &str, max: usize) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !s.starts_with(|c: char| c.is_ascii_alphabetic()) {
        s.insert_str(0, "p_");
    }
    s.truncate(max);
    s
}

fn deg(q: &Joints) -> Vec<f64> {
    q.to_degrees()
}

/// The generic CSV: `t,q1..qn` in seconds and radians, one waypoint per line.
pub fn to_csv(p: &ProgramPath) -> Result<String, ProgramError> {
    p.check()?;
    let mut s = crate::io::path_columns(p.robot.dof()).join(",");
    s.push('\n');
    for (t, q) in p.times.iter().zip(p.waypoints) {
        let _ = write!(s, "{t:.6}");
        for v in q.iter() {
            let _ = write!(s, ",{v:.9}");
        }
        s.push('\n');
    }
    Ok(s)
}

#[derive(Serialize)]
struct JsonProgram<'a> {
    name: &'a str,
    robot: &'a str,
    comment: &'a str,
    units: &'static str,
    waypoints: Vec<JsonWaypoint>,
}

#[derive(Serialize)]
struct JsonWaypoint {
    t: f64,
    q_deg: Vec<f64>,
}

/// The generic JSON: robot, units and waypoints with times.
pub fn to_json(p: &ProgramPath) -> Result<String, ProgramError> {
    p.check()?;
    let doc = JsonProgram {
        name: p.name,
        robot: &p.robot.name,
        comment: p.comment,
        units: "t in s, q_deg in degrees",
        waypoints: p
            .times
            .iter()
            .zip(p.waypoints)
            .map(|(t, q)| JsonWaypoint {
                t: *t,
                q_deg: deg(q),
            })
            .collect(),
    };
    Ok(serde_json::to_string_pretty(&doc).unwrap_or_default())
}

/// Four decimals, without a negative zero.
fn fixed4(v: f64) -> String {
    let s = format!("{v:.4}");
    if s == "-0.0000" { "0.0000".into() } else { s }
}

/// An ABB RAPID module: one `jointtarget` per waypoint and a `main` procedure of `MoveAbsJ`
/// moves, each lasting its segment's time (`\T`), blending (`z10`) through the intermediate
/// waypoints and stopping exactly (`fine`) at the last.
pub fn to_rapid(p: &ProgramPath) -> Result<String, ProgramError> {
    p.six_revolute("ABB RAPID")?;
    p.check()?;
    let module = identifier(&format!("rpar_{}", p.name), 32);
    let mut s = String::new();
    let _ = writeln!(s, "MODULE {module}");
    let _ = writeln!(
        s,
        "    ! Generated by rpar for {}: {}",
        p.robot.title,
        p.comment.replace('\n', " ")
    );
    let _ = writeln!(
        s,
        "    ! {} waypoints, {:.3} s",
        p.waypoints.len(),
        p.times.last().copied().unwrap_or(0.0)
    );
    for (i, q) in p.waypoints.iter().enumerate() {
        let d = deg(q).into_iter().map(fixed4).collect::<Vec<_>>().join(",");
        let _ = writeln!(
            s,
            "    CONST jointtarget jt{i} := [[{d}],[9E9,9E9,9E9,9E9,9E9,9E9]];"
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "    PROC main()");
    let _ = writeln!(s, "        MoveAbsJ jt0\\NoEOffs, v100, fine, tool0;");
    let n = p.waypoints.len();
    for i in 1..n {
        let dt = p.times[i] - p.times[i - 1];
        let zone = if i + 1 == n { "fine" } else { "z10" };
        let _ = writeln!(
            s,
            "        MoveAbsJ jt{i}\\NoEOffs, v1000\\T:={}, {zone}, tool0;",
            fixed4(dt.max(1e-3))
        );
    }
    let _ = writeln!(s, "    ENDPROC");
    let _ = writeln!(s, "ENDMODULE");
    Ok(s)
}

/// The share (1–100 %) of the joints' top speeds a segment needs to take `dt` seconds.
fn velocity_percent(robot: &RobotModel, a: &Joints, b: &Joints, dt: f64) -> u32 {
    let v = robot.vmax();
    let need = (0..robot.dof())
        .map(|i| (b[i] - a[i]).abs() / dt.max(1e-6) / v[i])
        .fold(0.0, f64::max);
    ((need * 100.0).ceil() as u32).clamp(1, 100)
}

/// A KUKA KRL program: the `.src` (PTP axis moves, each at the axis speed its segment needs,
/// approximated with `C_PTP` except the last) and its `.dat`.
pub fn to_krl(p: &ProgramPath) -> Result<(String, String), ProgramError> {
    p.six_revolute("KUKA KRL")?;
    p.check()?;
    let name = identifier(&format!("rpar_{}", p.name), 24).to_lowercase();
    let axis = |q: &Joints| {
        let d: Vec<String> = deg(q).into_iter().map(fixed4).collect();
        format!(
            "{{A1 {},A2 {},A3 {},A4 {},A5 {},A6 {}}}",
            d[0], d[1], d[2], d[3], d[4], d[5]
        )
    };
    let mut src = String::new();
    let _ = writeln!(src, "&ACCESS RVP");
    let _ = writeln!(src, "DEF {name}( )");
    let _ = writeln!(src, ";FOLD INI");
    let _ = writeln!(src, "  BAS (#INITMOV,0 )");
    let _ = writeln!(src, ";ENDFOLD (INI)");
    let _ = writeln!(
        src,
        "; Generated by rpar for {}: {}",
        p.robot.title,
        p.comment.replace('\n', " ")
    );
    let _ = writeln!(src, "$APO.CPTP = 10");
    let _ = writeln!(src, "BAS (#VEL_PTP,20 )");
    let _ = writeln!(src, "PTP {}", axis(&p.waypoints[0]));
    let n = p.waypoints.len();
    for i in 1..n {
        let pct = velocity_percent(
            p.robot,
            &p.waypoints[i - 1],
            &p.waypoints[i],
            p.times[i] - p.times[i - 1],
        );
        let _ = writeln!(src, "BAS (#VEL_PTP,{pct} )");
        let approx = if i + 1 == n { "" } else { " C_PTP" };
        let _ = writeln!(src, "PTP {}{approx}", axis(&p.waypoints[i]));
    }
    let _ = writeln!(src, "END");
    let mut dat = String::new();
    let _ = writeln!(dat, "&ACCESS RVP");
    let _ = writeln!(dat, "DEFDAT {name}");
    let _ = writeln!(dat, "; Waypoints of {} ({} points)", p.name, n);
    let _ = writeln!(
        dat,
        "DECL E6AXIS XSTART={}",
        axis(&p.waypoints[0]).replace('}', ",E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}")
    );
    let _ = writeln!(dat, "ENDDAT");
    Ok((src, dat))
}
