//! Criterion benchmarks of Class II: learning a curve from 4 demonstrations × 200 points (with
//! the model selection over hidden units and the re-parameterisation), and following a
//! 500-sample curve with IK and the CFV check at every sample.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use rpar_core::cfv::{Cfv, Sphere};
use rpar_core::curve::synth::{DemoNoise, KnownCurve, Shape, demonstrate};
use rpar_core::curve::{LearnSettings, learn};
use rpar_core::follow;
use rpar_core::job::JobControl;
use rpar_core::rng::SplitMix64;
use rpar_core::validity::{CheckSettings, Validator};

fn bench(c: &mut Criterion) {
    let curve = KnownCurve::new(Shape::BentSheet, Vector3::new(0.45, -0.3, 0.1));
    let mut rng = SplitMix64::new(4);
    let demos: Vec<_> = (0..4)
        .map(|i| demonstrate(&curve, i + 1, &DemoNoise::default(), &mut rng))
        .collect();
    let settings = LearnSettings::default();
    let learned = |demos: &[_]| {
        learn(demos, None, &settings, &JobControl::none())
            .unwrap_or_else(|e| panic!("the benchmark's demonstrations do not learn: {e}"))
    };
    let (curve, _) = learned(&demos);
    assert!(
        curve.length() > 0.1,
        "a learned curve of {} m",
        curve.length()
    );
    c.bench_function("learn/4x200", |b| {
        b.iter(|| black_box(learned(&demos).1.hidden));
    });
    // Following: a 0.42 m seam sampled 500 times, a CFV painted on the probe side.
    let robot = rpar_core::RobotModel::load("puma560").expect("the built-in PUMA 560");
    let pts: Vec<Vector3<f64>> = (0..500)
        .map(|i| {
            let u = f64::from(i) / 499.0;
            let pi = std::f64::consts::PI;
            Vector3::new(
                0.5 + 0.05 * (pi * u).sin(),
                -0.2 + 0.4 * u,
                0.1 + 0.04 * (2.0 * pi * u).sin(),
            )
        })
        .collect();
    let probe = pts[0] + Vector3::new(-0.15, 0.0, 0.25);
    let tan = follow::tangents(&pts);
    let first = follow::start_frame(&pts[0], &tan[0], &probe)
        .expect("the probe is off the seam's tangent: a start frame");
    let frames = follow::rotation_minimising_frames(&pts, &tan, &first);
    let mut spheres = Vec::new();
    for (p, f) in pts.iter().zip(&frames).step_by(8) {
        for d in [0.04, 0.09, 0.14] {
            spheres.push(Sphere {
                center: p + f.column(0) * d,
                radius: 0.085,
                stroke: 0,
            });
        }
    }
    let cfv = Cfv::from_spheres(spheres);
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let tool = follow::default_curve_t_tool(&robot);
    let fs = follow::FollowSettings::default();
    let followed = || {
        follow::follow(&v, &pts, &probe, &tool, &fs, &JobControl::none())
            .unwrap_or_else(|e| panic!("the benchmark seam is not followed: {e}"))
    };
    assert_eq!(followed().q.len(), pts.len(), "a configuration a sample");
    c.bench_function("follow/500", |b| {
        b.iter(|| black_box(followed().q.len()));
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
