//! KUKA KRL: a `.src` of `PTP` axis moves with `BAS(#VEL_PTP, …)` speeds, and its `.dat`.

use std::fmt::Write as _;

use super::{ProgramError, ProgramPath, deg, fixed4, identifier, velocity_percent};
use crate::robot::Joints;

/// A KUKA KRL program: the `.src` (PTP axis moves, each at the axis speed its segment needs,
/// approximated with `C_PTP` where the waypoint has a blend radius) and its `.dat`.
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
    let _ = writeln!(src, "; {}", p.provenance());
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
        let approx = if p.blend(i) > 0.0 { " C_PTP" } else { "" };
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
