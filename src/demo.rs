//! The headless demo (`rpar` or `rpar demo`): a tour of every built-in robot that exercises and
//! checks forward and inverse kinematics and the gravity torque, printed as a readable report.

use rpar_core::robot::builtins;
use rpar_core::{Joints, pose};

use crate::CliError;

/// Runs the demo and fails if any check fails.
pub fn run() -> Result<(), CliError> {
    println!("rpar headless demo: every stage built so far, checked as it runs");
    println!(
        "(the AR view opens with `rpar open`; `rpar screenshot` renders it without a display)\n"
    );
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
        match robot.ik(&tool, &Joints::zeros(robot.dof())) {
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
    failures += class_one()?;
    failures += class_two()?;
    if failures > 0 {
        return Err(CliError::Internal(format!("{failures} demo checks failed")));
    }
    println!("\nall checks passed");
    Ok(())
}

fn fmt(v: &Joints) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
    format!("[{}]", parts.join(", "))
}

/// Class I: the reference tube CFV, both planners, post-processing and timing.
fn class_one() -> Result<usize, CliError> {
    use rpar_core::job::JobControl;
    use rpar_core::plan::{
        BeamSearch, GravityEffort, PlanLimits, PlanProblem, Planner, RrtConnect, path_length,
        shortcut, smooth, time_parameterise,
    };
    use rpar_core::validity::{CheckSettings, Validator};
    println!("\n== Class I: pick-and-place through a painted tube (§3.3)");
    let (robot, a, b, cfv) = rpar_core::scenario::reference_task()?;
    let q = cfv.quality(0.006);
    println!(
        "   CFV: {} spheres, union volume {:.4} ± {:.4} m³, hull fill {:.2}, sphericity {:.2}",
        q.sphere_count,
        q.union_volume.estimate,
        q.union_volume.error_bound,
        q.hull_fill,
        q.sphericity
    );
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let mut failures = 0;
    let beam = BeamSearch::default();
    let rrt = RrtConnect::default();
    for planner in [&beam as &dyn Planner, &rrt] {
        let problem = PlanProblem {
            validator: &v,
            start: a,
            goal: b,
            limits: PlanLimits::default(),
            cost: &GravityEffort,
        };
        match planner.plan(&problem, &JobControl::none()) {
            Ok(out) => {
                let post = smooth(&v, &shortcut(&v, &out.waypoints), 2, 0.25);
                let timed = time_parameterise(&robot, &post, 0.01, 1.0);
                println!(
                    "   {:<11} {:>6.1} ms, {:>5} validity checks, {:>4} waypoints → {} after shortcut and smoothing, {:.2} rad, {:.2} s at full speed, effort {:.1} J",
                    planner.name(),
                    out.stats.planning_ms,
                    out.stats.validity_checks,
                    out.waypoints.len(),
                    post.len(),
                    path_length(&post),
                    timed.duration,
                    out.effort.effort
                );
                let ok = post
                    .windows(2)
                    .all(|w| v.check_segment(&w[0], &w[1]).is_ok());
                if !ok {
                    println!("   the post-processed path left the CFV");
                    failures += 1;
                }
            }
            Err(e) => {
                println!("   {}: {e}", planner.name());
                failures += 1;
            }
        }
    }
    Ok(failures)
}

/// Class II: learn the bent-sheet seam from three noisy traces and report the error.
fn class_two() -> Result<usize, CliError> {
    use nalgebra::Vector3;
    use rpar_core::curve::synth::{DemoNoise, KnownCurve, Shape, demonstrate, metrics};
    use rpar_core::curve::{LearnSettings, learn};
    use rpar_core::job::JobControl;
    println!("\n== Class II: a seam learned from three traces (§4.2)");
    let truth = KnownCurve::new(Shape::BentSheet, Vector3::new(0.45, -0.3, 0.1));
    let mut rng = rpar_core::rng::SplitMix64::new(3);
    let noise = DemoNoise {
        sigma: 0.002,
        ..DemoNoise::default()
    };
    let demos: Vec<_> = (1..=3)
        .map(|i| demonstrate(&truth, i, &noise, &mut rng))
        .collect();
    let started = std::time::Instant::now();
    let (curve, report) = learn(&demos, None, &LearnSettings::default(), &JobControl::none())
        .map_err(|e| CliError::Internal(e.to_string()))?;
    let pts: Vec<Vector3<f64>> = curve.sample(400).iter().map(|s| s.p).collect();
    let m = metrics(&pts, &truth);
    println!(
        "   H = {} by evidence (tried {:?}), α = {:.3}, β = {:.0} (noise {:.1} mm), γ = {:.1}, {} re-parameterisations, {:.0} ms",
        report.hidden,
        report
            .hidden_tried
            .iter()
            .map(|(h, _)| *h)
            .collect::<Vec<_>>(),
        report.alpha,
        report.beta,
        report.noise_sd * 1e3,
        report.gamma,
        report.iterations.len() - 1,
        started.elapsed().as_secs_f64() * 1e3
    );
    println!(
        "   learned curve vs truth: RMS {:.2} mm, max {:.2} mm (trace noise {:.1} mm per axis)",
        m.rms * 1e3,
        m.max * 1e3,
        noise.sigma * 1e3
    );
    Ok(usize::from(m.rms > noise.sigma))
}
