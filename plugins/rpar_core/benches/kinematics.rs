//! Criterion benchmarks of the kinematics and torque core, per call: FK, the Jacobian and the
//! gravity torque on every built-in; IK on every solver family — the spherical-wrist closed form
//! (`puma560`, `irb120`, `kr6r900`), the three-parallel-axes closed form (`ur5e`), the numerical
//! 6-joint solver (a PUMA with a 5 cm wrist offset, from the test data) and the 7-joint solver
//! (`panda`); and loading the `ur5e` URDF with its meshes.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use rpar_core::rng::SplitMix64;
use rpar_core::robot::urdf::{LoadOptions, from_urdf_str};
use rpar_core::robot::{Geometry, collision};
use rpar_core::{Joints, RobotModel};

fn configurations(robot: &RobotModel, n: usize) -> Vec<Joints> {
    let mut rng = SplitMix64::new(9);
    (0..n)
        .map(|_| {
            Joints::from_fn(robot.dof(), |i| {
                rng.range(robot.links[i].limits.0, robot.links[i].limits.1)
            })
        })
        .collect()
}

/// The PUMA 560 URDF of the tests with a 5 cm offset before joint 6: no closed form.
fn offset_puma() -> Option<RobotModel> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/urdf");
    let text = std::fs::read_to_string(dir.join("puma560.urdf")).ok()?;
    let text = text.replacen(
        r#"<child link="link6"/><origin xyz="0.000000000"#,
        r#"<child link="link6"/><origin xyz="0.050000000"#,
        1,
    );
    let mut r = from_urdf_str(&text, &dir.join("offset.urdf"), &LoadOptions::default()).ok()?;
    r.name = "puma_offset".into();
    Some(r)
}

fn bench(c: &mut Criterion) {
    let mut robots: Vec<RobotModel> = ["puma560", "irb120", "kr6r900", "ur5e", "panda"]
        .iter()
        .filter_map(|n| RobotModel::load(n).ok())
        .collect();
    robots.extend(offset_puma());
    for robot in &robots {
        let name = robot.name.as_str();
        let qs = configurations(robot, 256);
        let poses: Vec<_> = qs.iter().map(|q| robot.fk(q)).collect();
        // Seeds a probe-following step away: 0.02 rad per joint.
        let mut rng = SplitMix64::new(4);
        let near: Vec<Joints> = qs
            .iter()
            .map(|q| q + Joints::from_fn(q.len(), |_| rng.range(-0.02, 0.02)))
            .collect();
        let mut i = 0;
        c.bench_function(&format!("{name}/fk"), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(robot.fk(black_box(&qs[i])))
            });
        });
        c.bench_function(&format!("{name}/ik_all_solutions"), |b| {
            b.iter(|| {
                i = (i + 1) % poses.len();
                black_box(robot.ik(black_box(&poses[i]), &robot.home).map(|s| s.len()))
            });
        });
        c.bench_function(&format!("{name}/ik_nearest_from_nearby_seed"), |b| {
            b.iter(|| {
                i = (i + 1) % poses.len();
                black_box(
                    robot
                        .ik_nearest(black_box(&poses[i]), &near[i])
                        .map(|s| s.q),
                )
            });
        });
        if robot.solver.dh().is_some() {
            c.bench_function(&format!("{name}/ik_closed_form_only"), |b| {
                b.iter(|| {
                    i = (i + 1) % poses.len();
                    black_box(
                        robot
                            .ik_unlimited(black_box(&poses[i]), &robot.home)
                            .map(|s| s.len()),
                    )
                });
            });
        }
        c.bench_function(&format!("{name}/jacobian"), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(robot.jacobian(black_box(&qs[i])))
            });
        });
        c.bench_function(&format!("{name}/gravity_torque"), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(robot.gravity_torque(black_box(&qs[i])))
            });
        });
    }
    // The UR5e from its URDF, with every visual mesh read into triangles (what the view draws).
    let mut group = c.benchmark_group("urdf");
    group.sample_size(10);
    group.bench_function("ur5e_load_with_meshes", |b| {
        b.iter(|| {
            let r = RobotModel::load("ur5e").ok()?;
            let mut triangles = 0;
            for v in &r.visuals {
                if let Geometry::Mesh {
                    path: Some(p),
                    scale,
                    ..
                } = &v.geometry
                {
                    triangles += collision::triangles(p, *scale).ok()?.indices.len() / 3;
                }
            }
            Some(black_box(triangles))
        });
    });
    group.finish();
    // Registration of the robot to B from 20 robot poses with marker observations (0.5 mm,
    // 0.1° of noise): the closed form and the robust refinement with its σ.
    let pairs = rpar_core::register::synthetic_pairs(
        &rpar_core::pose::from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 0.05]),
        &rpar_core::pose::from_xyz_rpy([0.02, -0.01, 0.06], [0.2, -0.1, 1.5]),
        20,
        0.5,
        0.1,
        3,
    );
    let settings = rpar_core::register::RegisterSettings::default();
    c.bench_function("register/20_pairs", |b| {
        b.iter(|| {
            black_box(
                rpar_core::register::register_pairs(black_box(&pairs), &settings).map(|r| r.rms_mm),
            )
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
