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
fn offset_puma() -> RobotModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/urdf");
    let text = std::fs::read_to_string(dir.join("puma560.urdf"))
        .unwrap_or_else(|e| panic!("tests/data/urdf/puma560.urdf: {e}"));
    let text = text.replacen(
        r#"<child link="link6"/><origin xyz="0.000000000"#,
        r#"<child link="link6"/><origin xyz="0.050000000"#,
        1,
    );
    let mut r = from_urdf_str(&text, &dir.join("offset.urdf"), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("the offset PUMA: {e}"));
    r.name = "puma_offset".into();
    r
}

fn bench(c: &mut Criterion) {
    let mut robots: Vec<RobotModel> = ["puma560", "irb120", "kr6r900", "ur5e", "panda"]
        .iter()
        .map(|n| RobotModel::load(n).unwrap_or_else(|e| panic!("built-in robot {n}: {e}")))
        .collect();
    robots.push(offset_puma());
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
        // Every pose is the FK of joints inside the limits. The closed forms answer each, from
        // the home and from a nearby seed; the numerical solvers nearly each (their misses are
        // printed, and at most a tenth is allowed). The IK benchmarks time the poses answered,
        // so that they never time a failure.
        let closed = robot.solver.dh().is_some();
        let least = if closed {
            poses.len()
        } else {
            poses.len() * 9 / 10
        };
        let answered = |what: &str, ok: &dyn Fn(usize) -> bool| -> Vec<usize> {
            let a: Vec<usize> = (0..poses.len()).filter(|&k| ok(k)).collect();
            eprintln!(
                "{name}: IK {what} answers {} of {} poses",
                a.len(),
                poses.len()
            );
            assert!(
                a.len() >= least,
                "{name}: IK {what} answers {} of {} poses, fewer than {least}",
                a.len(),
                poses.len()
            );
            a
        };
        let from_home = answered("from the home", &|k| {
            robot
                .ik(&poses[k], &robot.home)
                .is_ok_and(|s| !s.is_empty())
        });
        let from_near = answered("from a nearby seed", &|k| {
            robot.ik_nearest(&poses[k], &near[k]).is_ok()
        });
        let mut i = 0;
        c.bench_function(&format!("{name}/fk"), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(robot.fk(black_box(&qs[i])))
            });
        });
        c.bench_function(&format!("{name}/ik_all_solutions"), |b| {
            b.iter(|| {
                i = (i + 1) % from_home.len();
                let sols = robot
                    .ik(black_box(&poses[from_home[i]]), &robot.home)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
                black_box(sols.len())
            });
        });
        c.bench_function(&format!("{name}/ik_nearest_from_nearby_seed"), |b| {
            b.iter(|| {
                i = (i + 1) % from_near.len();
                let k = from_near[i];
                let s = robot
                    .ik_nearest(black_box(&poses[k]), &near[k])
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
                black_box(s.q)
            });
        });
        if robot.solver.dh().is_some() {
            c.bench_function(&format!("{name}/ik_closed_form_only"), |b| {
                b.iter(|| {
                    i = (i + 1) % poses.len();
                    let sols = robot
                        .ik_unlimited(black_box(&poses[i]), &robot.home)
                        .unwrap_or_else(|e| panic!("{name}: {e}"));
                    black_box(sols.len())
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
            let r = RobotModel::load("ur5e").expect("the built-in UR5e");
            let mut triangles = 0;
            for v in &r.visuals {
                if let Geometry::Mesh {
                    path: Some(p),
                    scale,
                    ..
                } = &v.geometry
                {
                    triangles += collision::triangles(p, *scale)
                        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
                        .indices
                        .len()
                        / 3;
                }
            }
            assert!(triangles > 0, "the UR5e's meshes have triangles");
            black_box(triangles)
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
    let register = |pairs: &[_]| {
        rpar_core::register::register_pairs(pairs, &settings)
            .unwrap_or_else(|e| panic!("20 synthetic pairs do not register: {e}"))
    };
    assert!(
        register(&pairs).rms_mm < 2.0,
        "0.5 mm of noise registers within 2 mm"
    );
    c.bench_function("register/20_pairs", |b| {
        b.iter(|| black_box(register(black_box(&pairs)).rms_mm));
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
