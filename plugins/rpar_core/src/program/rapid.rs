//! ABB RAPID: a module of `MoveAbsJ` joint moves, each timed with `\T`.

use std::fmt::Write as _;

use super::{ProgramError, ProgramPath, deg, fixed4, identifier};

/// RAPID's predefined zones (mm), for a blend radius.
const ZONES_MM: [u32; 13] = [1, 5, 10, 15, 20, 30, 40, 50, 60, 80, 100, 150, 200];

/// The largest predefined zone inside a blend radius (m), or `fine`.
fn zone(radius: f64) -> String {
    ZONES_MM
        .iter()
        .rev()
        .find(|&&z| f64::from(z) <= radius * 1e3 + 1e-9)
        .map_or_else(|| "fine".to_string(), |z| format!("z{z}"))
}

/// An ABB RAPID module: one `jointtarget` per waypoint and a `main` procedure of `MoveAbsJ`
/// moves, each lasting its segment's time (`\T`), stopping exactly (`fine`) at the start,
/// the stops and the goal and elsewhere blending with the largest predefined zone inside the
/// waypoint's blend radius (`fine` when it has none).
pub fn to_rapid(p: &ProgramPath) -> Result<String, ProgramError> {
    p.six_revolute("ABB RAPID")?;
    p.check()?;
    let module = identifier(&format!("rpar_{}", p.name), 32);
    let mut s = String::new();
    let _ = writeln!(s, "MODULE {module}");
    let _ = writeln!(s, "    ! {}", p.provenance());
    let _ = writeln!(s, "    ! {}", p.summary());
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
        let zone = zone(p.blend(i));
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
