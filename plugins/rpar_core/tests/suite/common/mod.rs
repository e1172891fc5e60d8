//! Helpers shared by the core's integration tests.
#![allow(dead_code)]

use rpar_core::rng::SplitMix64;
use rpar_core::{Joints, RobotModel};

/// A uniform random configuration inside the joint limits.
pub fn random_q(robot: &RobotModel, rng: &mut SplitMix64) -> Joints {
    Joints::from_fn(robot.dof(), |i| {
        let (lo, hi) = robot.links[i].limits;
        rng.range(lo, hi)
    })
}

/// Angle difference wrapped to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut v = a.rem_euclid(t);
    if v > std::f64::consts::PI {
        v -= t;
    }
    v
}

/// Every built-in robot.
pub fn robots() -> Vec<RobotModel> {
    rpar_core::robot::builtins().expect("built-ins load")
}

/// `n` spheres with centres uniform in a 0.5 m cube about the origin and radii uniform from
/// `min_radius` to 0.2 m.
pub fn random_spheres(
    rng: &mut SplitMix64,
    n: usize,
    min_radius: f64,
) -> Vec<rpar_core::cfv::Sphere> {
    (0..n)
        .map(|_| rpar_core::cfv::Sphere {
            center: nalgebra::Vector3::new(
                rng.range(-0.25, 0.25),
                rng.range(-0.25, 0.25),
                rng.range(-0.25, 0.25),
            ),
            radius: rng.range(min_radius, 0.2),
            stroke: 0,
        })
        .collect()
}
