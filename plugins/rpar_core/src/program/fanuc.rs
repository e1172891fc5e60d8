//! Fanuc TP source (`.ls`, the ASCII form a controller with ASCII Upload loads): the `/PROG`,
//! `/ATTR`, `/MN` and `/POS` sections. Each waypoint is a position in joint representation
//! (`J1=… deg`, group 1, `UF : 0, UT : 1`) reached by a joint move `J P[i]` that lasts its
//! segment's time (`msec`), `FINE` at the start, the stops and the goal and `CNT` where the
//! waypoint has a blend radius (`CNT100` at [`CNT_FULL`] and above, in proportion below). The
//! first move runs at 20 % from wherever the arm is.
//!
//! The joint values are the robot file's. Fanuc's controllers report J3 relative to the
//! horizon (the J2/J3 interaction); a Fanuc arm modelled with independent J2 and J3 (as the
//! ROS-Industrial URDFs are) needs `J3 + J2` there.

use std::fmt::Write as _;

use super::{ProgramError, ProgramPath, deg, fixed4, identifier};

/// The blend radius (m) written as `CNT100`.
pub const CNT_FULL: f64 = 0.05;

/// The longest joint move in milliseconds the `msec` unit takes; longer ones use `sec`.
const MSEC_MAX: f64 = 32_000.0;

/// The date as `YY-MM-DD` and the time as `HH:MM:SS`, UTC, from the system clock.
fn stamp() -> (String, String) {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (proleptic Gregorian).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (
        format!("{:02}-{m:02}-{d:02}", y % 100),
        format!("{:02}:{:02}:{:02}", rem / 3600, rem / 60 % 60, rem % 60),
    )
}

/// The termination for a blend radius (m).
fn termination(r: f64) -> String {
    if r <= 0.0 {
        "FINE".into()
    } else {
        format!(
            "CNT{}",
            ((r / CNT_FULL * 100.0).round() as u32).clamp(1, 100)
        )
    }
}

/// The speed of a joint move that lasts `dt` seconds.
fn timed(dt: f64) -> String {
    let ms = (dt * 1e3).round().max(1.0);
    if ms <= MSEC_MAX {
        format!("{ms:.0}msec")
    } else {
        format!("{:.1}sec", dt)
    }
}

/// The Fanuc TP source of `p`.
pub fn to_ls(p: &ProgramPath) -> Result<String, ProgramError> {
    p.six_revolute("Fanuc TP")?;
    p.check()?;
    // Program names: letters, digits and `_`, starting with a letter, at most 8 characters on
    // the controllers that allow the fewest.
    let name = identifier(p.name, 8).to_uppercase();
    let n = p.waypoints.len();
    let mut mn = Vec::new();
    mn.push(format!(
        "!rpar {} ;",
        identifier(&p.robot.name, 20).to_uppercase()
    ));
    mn.push("J P[1] 20% FINE    ;".to_string());
    for i in 1..n {
        mn.push(format!(
            "J P[{}] {} {}    ;",
            i + 1,
            timed(p.times[i] - p.times[i - 1]),
            termination(p.blend(i))
        ));
    }
    let (date, time) = stamp();
    let comment: String = format!("rpar {}", p.name)
        .chars()
        .filter(|c| c.is_ascii_graphic() || *c == ' ')
        .filter(|c| *c != '"')
        .take(16)
        .collect();
    let mut s = String::new();
    let _ = writeln!(s, "/PROG  {name}");
    let _ = writeln!(s, "/ATTR");
    let _ = writeln!(s, "OWNER\t\t= MNEDITOR;");
    let _ = writeln!(s, "COMMENT\t\t= \"{comment}\";");
    let _ = writeln!(s, "PROG_SIZE\t= 0;");
    let _ = writeln!(s, "CREATE\t\t= DATE {date}  TIME {time};");
    let _ = writeln!(s, "MODIFIED\t= DATE {date}  TIME {time};");
    let _ = writeln!(s, "FILE_NAME\t= ;");
    let _ = writeln!(s, "VERSION\t\t= 0;");
    let _ = writeln!(s, "LINE_COUNT\t= {};", mn.len());
    let _ = writeln!(s, "MEMORY_SIZE\t= 0;");
    let _ = writeln!(s, "PROTECT\t\t= READ_WRITE;");
    let _ = writeln!(s, "TCD:  STACK_SIZE\t= 0,");
    let _ = writeln!(s, "      TASK_PRIORITY\t= 50,");
    let _ = writeln!(s, "      TIME_SLICE\t= 0,");
    let _ = writeln!(s, "      BUSY_LAMP_OFF\t= 0,");
    let _ = writeln!(s, "      ABORT_REQUEST\t= 0,");
    let _ = writeln!(s, "      PAUSE_REQUEST\t= 0;");
    let _ = writeln!(s, "DEFAULT_GROUP\t= 1,*,*,*,*;");
    let _ = writeln!(s, "CONTROL_CODE\t= 00000000 00000000;");
    let _ = writeln!(s, "/MN");
    for (k, line) in mn.iter().enumerate() {
        let _ = writeln!(s, "{:>4}:{line}", k + 1);
    }
    let _ = writeln!(s, "/POS");
    for (i, q) in p.waypoints.iter().enumerate() {
        let d: Vec<String> = deg(q).into_iter().map(fixed4).collect();
        let _ = writeln!(s, "P[{}]{{", i + 1);
        let _ = writeln!(s, "   GP1:");
        let _ = writeln!(s, "\tUF : 0, UT : 1,");
        let _ = writeln!(
            s,
            "\tJ1= {:>10} deg,\tJ2= {:>10} deg,\tJ3= {:>10} deg,",
            d[0], d[1], d[2]
        );
        let _ = writeln!(
            s,
            "\tJ4= {:>10} deg,\tJ5= {:>10} deg,\tJ6= {:>10} deg",
            d[3], d[4], d[5]
        );
        let _ = writeln!(s, "}};");
    }
    let _ = writeln!(s, "/END");
    Ok(s)
}
