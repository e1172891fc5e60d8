//! The headless demo (`rpar` or `rpar demo`): a tour of every built-in robot that exercises and
//! checks forward and inverse kinematics and the gravity torque, printed as a readable report.

use rpar_core::robot::builtins;
use rpar_core::{Joints, pose};

use crate::CliError;

/// Runs the demo and fails if any check fails.
pub fn run() -> Result<(), CliError> {
    println!("rpar headless demo: robot kinematics and torque core");
    println!("(the AR window, CFV, planners and curve learning arrive in later stages)\n");
    let mut failures = 0;
    for robot in builtins()? {
        println!(
            "== {} — {} ({})",
            robot.name, robot.title, robot.manufacturer
        );
        let q = robot.home;
        let tool = robot.fk(&q);
        let p = tool.translation.vector;
        println!("   home q (deg)      = {}", fmt(&q.map(f64::to_degrees)));
        println!(
            "   tool position (m) = [{:.4}, {:.4}, {:.4}]",
            p.x, p.y, p.z
        );
        match robot.ik(&tool, &Joints::zeros()) {
            Ok(sols) => {
                let worst = sols
                    .iter()
                    .map(|s| {
                        let (dp, da) = pose::distance(&robot.fk(&s.q), &tool);
                        dp.max(da)
                    })
                    .fold(0.0, f64::max);
                let found = sols.iter().any(|s| (s.q - q).norm() < 1e-7);
                println!(
                    "   IK: {} solutions inside the limits, worst FK residual {:.1e}, home among them: {}",
                    sols.len(),
                    worst,
                    found
                );
                if !found || worst > 1e-9 {
                    failures += 1;
                }
            }
            Err(e) => {
                println!("   IK failed: {e}");
                failures += 1;
            }
        }
        let tau = robot.gravity_torque(&q);
        println!("   gravity torque (N·m) = {}", fmt(&tau));
        println!("   manipulability = {:.4}", robot.manipulability(&q));
    }
    let puma = rpar_core::RobotModel::load("puma560")?;
    let qn = Joints::from([
        0.0,
        std::f64::consts::FRAC_PI_4,
        std::f64::consts::PI,
        0.0,
        std::f64::consts::FRAC_PI_4,
        0.0,
    ]);
    let g = puma.gravity_torque(&qn);
    let published = [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0];
    let ok = g.iter().zip(published).all(|(a, b)| (a - b).abs() < 5e-5);
    println!(
        "\nPUMA 560 gravload(qn) = {}\n   Robotics Toolbox    = {:?}  {}",
        fmt(&g),
        published,
        if ok { "(agrees)" } else { "(DISAGREES)" }
    );
    if !ok {
        failures += 1;
    }
    if failures > 0 {
        return Err(CliError {
            message: format!("{failures} demo checks failed"),
            code: 1,
        });
    }
    println!("\nall checks passed");
    Ok(())
}

fn fmt(v: &Joints) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
    format!("[{}]", parts.join(", "))
}
