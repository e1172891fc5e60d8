//! Criterion benchmarks of the kinematics and torque core: FK, IK with all branches, the
//! Jacobian and the gravity torque, per call, on the built-in robots.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rpar_core::rng::SplitMix64;
use rpar_core::{Joints, RobotModel};

fn configurations(robot: &RobotModel, n: usize) -> Vec<Joints> {
    let mut rng = SplitMix64::new(9);
    (0..n)
        .map(|_| {
            Joints::from_fn(6, |i| {
                rng.range(robot.links[i].limits.0, robot.links[i].limits.1)
            })
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    for name in ["puma560", "irb120", "kr6r900"] {
        let Ok(robot) = RobotModel::load(name) else {
            continue;
        };
        let qs = configurations(&robot, 256);
        let poses: Vec<_> = qs.iter().map(|q| robot.fk(q)).collect();
        let mut i = 0;
        c.bench_function(&format!("{name}/fk"), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(robot.fk(black_box(&qs[i])))
            });
        });
        c.bench_function(&format!("{name}/ik_all_branches"), |b| {
            b.iter(|| {
                i = (i + 1) % poses.len();
                black_box(robot.ik(black_box(&poses[i]), &robot.home).map(|s| s.len()))
            });
        });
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
