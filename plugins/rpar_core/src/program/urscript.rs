//! Universal Robots URScript (`.script`), in the shape PolyScope saves a program: one
//! `def name(): … end`.
//!
//! - [`UrMotion::Movej`]: `movej(q, a, v, r)` per waypoint. `q` is in rad. `a` and `v` are the
//!   leading axis's (the joint that moves farthest) acceleration and top speed, chosen so that
//!   the controller's trapezoid takes the segment's time: the move is the timed path's
//!   synchronised segment. `r` is the waypoint's blend radius (m), absent at the start,
//!   the stops and the goal.
//! - [`UrMotion::Servoj`]: a `movej` to the start, then one `servoj(q, t=0.002, …)` per 2 ms
//!   sample of the timed path (the controller's 500 Hz), then `stopj`.

use std::fmt::Write as _;

use super::{ProgramError, ProgramPath, UrMotion, identifier};

/// The controller's servo period (s).
pub const SERVO_PERIOD: f64 = 0.002;

/// Speed and acceleration of the move to the first waypoint, from wherever the arm is
/// (rad/s, rad/s²): a cautious approach, as RAPID's `v100` and KRL's `BAS(#VEL_PTP, 20)`.
const APPROACH: (f64, f64) = (0.5, 1.0);

fn list(q: &crate::Joints) -> String {
    let v: Vec<String> = q.iter().map(|x| format!("{x:.9}")).collect();
    format!("[{}]", v.join(", "))
}

/// `x` with six significant decimals, never in exponent form.
fn num(x: f64) -> String {
    format!("{x:.6}")
}

/// The URScript program of `p`.
pub fn to_urscript(p: &ProgramPath, motion: UrMotion) -> Result<String, ProgramError> {
    p.six_revolute("URScript")?;
    p.check()?;
    let name = identifier(&format!("rpar_{}", p.name), 63);
    let n = p.waypoints.len();
    let mut s = String::new();
    let _ = writeln!(s, "def {name}():");
    let _ = writeln!(s, "  # {}", p.provenance());
    let _ = writeln!(
        s,
        "  # {}; q in rad, a in rad/s^2, v in rad/s, r in m",
        p.summary()
    );
    let _ = writeln!(
        s,
        "  movej({}, a={}, v={})",
        list(&p.waypoints[0]),
        num(APPROACH.1),
        num(APPROACH.0)
    );
    match motion {
        UrMotion::Movej => {
            for i in 1..n {
                let (profile, dq) = p.segment(i);
                let lead = dq.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                if lead == 0.0 {
                    // No motion: hold for the segment's time.
                    let _ = writeln!(s, "  sleep({})", num(p.times[i] - p.times[i - 1]));
                    continue;
                }
                let r = p.blend(i);
                let blend = if r > 0.0 {
                    format!(", r={}", num(r))
                } else {
                    String::new()
                };
                let _ = writeln!(
                    s,
                    "  movej({}, a={}, v={}{blend})",
                    list(&p.waypoints[i]),
                    num(profile.a * lead),
                    num(profile.v * lead)
                );
            }
        }
        UrMotion::Servoj => {
            let end = p.times[n - 1];
            let steps = (end / SERVO_PERIOD - 1e-9).ceil().max(0.0) as usize;
            let mut seg = 1;
            for k in 1..=steps {
                let t = (k as f64 * SERVO_PERIOD).min(end);
                while seg + 1 < n && p.times[seg] < t {
                    seg += 1;
                }
                let q = if k == steps {
                    p.waypoints[n - 1]
                } else {
                    let (profile, dq) = p.segment(seg);
                    p.waypoints[seg - 1] + dq * profile.at(t - p.times[seg - 1]).0
                };
                let _ = writeln!(
                    s,
                    "  servoj({}, t={}, lookahead_time=0.1, gain=300)",
                    list(&q),
                    num(SERVO_PERIOD)
                );
            }
            let _ = writeln!(s, "  stopj({})", num(APPROACH.1 * 2.0));
        }
    }
    let _ = writeln!(s, "end");
    Ok(s)
}
