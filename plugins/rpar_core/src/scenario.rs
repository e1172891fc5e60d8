//! Synthetic task generators for demos, tests and benchmarks: CFVs shaped like what a user
//! paints for a pick-and-place move.

use nalgebra::{Point3, Vector3};

use crate::cfv::{Cfv, Sphere};
use crate::robot::{Joints, RobotModel};

/// The centre of the end-effector bounding cylinder at `q` (base frame).
pub fn end_effector_centre(robot: &RobotModel, q: &Joints) -> Vector3<f64> {
    let p = robot.end_effector_pose(q) * Point3::new(0.0, 0.0, robot.end_effector.length * 0.5);
    p.coords
}

/// A tube of `n` spheres of radius `radius` whose centres run along an arc from the
/// end-effector centre at `a` to that at `b`, bulging by `bulge` metres along `up` half way.
pub fn arc_tube(
    robot: &RobotModel,
    a: &Joints,
    b: &Joints,
    n: usize,
    radius: f64,
    bulge: f64,
    up: Vector3<f64>,
) -> Cfv {
    let (ca, cb) = (end_effector_centre(robot, a), end_effector_centre(robot, b));
    let n = n.max(2);
    let spheres = (0..n)
        .map(|i| {
            let s = i as f64 / (n - 1) as f64;
            let c = ca + (cb - ca) * s + up * (bulge * (std::f64::consts::PI * s).sin());
            Sphere {
                center: c,
                radius,
                stroke: 1,
            }
        })
        .collect();
    Cfv::from_spheres(spheres)
}

/// The reference Class I task of the benchmarks: a PUMA 560 move between two table-top poses
/// through a tube of 40 spheres of radius 0.12 m that arcs 0.2 m upwards.
pub fn reference_task() -> Result<(RobotModel, Joints, Joints, Cfv), crate::robot::RobotError> {
    let robot = RobotModel::load("puma560")?;
    let a = Joints::from([-0.4, 0.7, -2.3, 0.0, -0.5, 0.0]);
    let b = Joints::from([0.6, 0.5, -2.0, 0.3, -0.8, 0.4]);
    let cfv = arc_tube(&robot, &a, &b, 40, 0.12, 0.2, Vector3::z());
    Ok((robot, a, b, cfv))
}
