//! Criterion benchmarks of the CFV: the conservative end-effector cylinder check against
//! volumes of 100 to 100k spheres, inside (the expensive, common case) and straddling the edge;
//! and meshing the union's boundary for drawing (the window's surface job).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use rpar_core::cfv::{Cfv, ContainSettings, Sphere};
use rpar_core::pose::{self, Pose};
use rpar_core::rng::SplitMix64;

/// A painted-like CFV: spheres of radius 6 cm on a jittered lattice of spacing 3 cm filling a
/// cube that grows with the count, so the density stays that of a condensed painting.
fn lattice_cfv(n: usize, rng: &mut SplitMix64) -> (Cfv, f64) {
    let (r, spacing) = (0.06, 0.03);
    let side = (n as f64).cbrt().ceil() as usize;
    let mut spheres = Vec::with_capacity(n);
    'outer: for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                if spheres.len() == n {
                    break 'outer;
                }
                let c = Vector3::new(i as f64, j as f64, k as f64) * spacing
                    + Vector3::new(
                        rng.range(-0.005, 0.005),
                        rng.range(-0.005, 0.005),
                        rng.range(-0.005, 0.005),
                    );
                spheres.push(Sphere {
                    center: c,
                    radius: r,
                    stroke: 0,
                });
            }
        }
    }
    (Cfv::from_spheres(spheres), side as f64 * spacing)
}

fn poses(centre: Vector3<f64>, jitter: f64, rng: &mut SplitMix64) -> Vec<Pose> {
    (0..64)
        .map(|_| {
            // The cylinder's centre near `centre`; the pose is its base, 7.5 cm back along z.
            let rpy = [
                rng.range(-3.0, 3.0),
                rng.range(-1.5, 1.5),
                rng.range(-3.0, 3.0),
            ];
            let p = pose::from_xyz_rpy([0.0; 3], rpy);
            let c = centre
                + Vector3::new(
                    rng.range(-jitter, jitter),
                    rng.range(-jitter, jitter),
                    rng.range(-jitter, jitter),
                );
            let base = c - p.rotation * Vector3::new(0.0, 0.0, 0.075);
            pose::from_xyz_rpy(base.into(), rpy)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut rng = SplitMix64::new(1);
    let settings = ContainSettings::default();
    // The 100k-sphere volume only when benchmarking (`cargo bench` passes `--bench`): in the
    // suite's test-mode run of every benchmark its build was most of this one's time.
    let benchmarking = std::env::args().any(|a| a == "--bench");
    let sizes: &[usize] = if benchmarking {
        &[100, 1_000, 10_000, 100_000]
    } else {
        &[100, 1_000, 10_000]
    };
    for &n in sizes {
        let (cfv, side) = lattice_cfv(n, &mut rng);
        let mid = Vector3::repeat(side * 0.5 - 0.015);
        let inside = poses(mid, 0.01, &mut rng);
        let hits = inside
            .iter()
            .filter(|p| cfv.contains_cylinder(p, 0.04, 0.15, &settings).inside)
            .count();
        assert!(hits > 48, "the benchmark cylinders are inside ({hits}/64)");
        let mut i = 0;
        c.bench_function(&format!("cfv_cylinder_inside/{n}"), |b| {
            b.iter(|| {
                i = (i + 1) % inside.len();
                black_box(
                    cfv.contains_cylinder(black_box(&inside[i]), 0.04, 0.15, &settings)
                        .inside,
                )
            });
        });
        if n <= 10_000 {
            let spheres = cfv.spheres().to_vec();
            c.bench_function(&format!("cfv_union_surface/{n}"), |b| {
                b.iter(|| black_box(rpar_core::cfv::union_surface(black_box(&spheres), 0.02)));
            });
        }
        if n <= 10_000 {
            let spheres = cfv.spheres().to_vec();
            c.bench_function(&format!("cfv_field_build/{n}"), |b| {
                b.iter(|| black_box(rpar_core::cfv::DepthField::build(black_box(&spheres))));
            });
        }
        // Straddling a face of the volume: fails at the first unresolved box.
        let edge = poses(Vector3::new(mid.x, mid.y, side), 0.01, &mut rng);
        c.bench_function(&format!("cfv_cylinder_edge/{n}"), |b| {
            b.iter(|| {
                i = (i + 1) % edge.len();
                black_box(
                    cfv.contains_cylinder(black_box(&edge[i]), 0.04, 0.15, &settings)
                        .inside,
                )
            });
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
