//! The learner judged against the truth: on every synthetic set and the case studies' own
//! demonstrations, the learned curve's RMS and largest orthogonal error against the true
//! curve, and how often its error bars cover the truth. Each is held to the figures measured
//! on 2026-12-25 (commit de695c4): no worse by more than 2 % or 0.01 mm, whichever is larger,
//! so that a faster learner is kept only if it is as accurate.

use nalgebra::Vector3;
use rpar_core::curve::synth::{DemoNoise, KnownCurve, Shape, demonstrate, metrics};
use rpar_core::curve::{Demo, LearnSettings, learn};
use rpar_core::job::JobControl;
use rpar_core::rng::SplitMix64;

/// A set: its name, its traces and the true curve.
fn sets() -> Vec<(String, Vec<Demo>, KnownCurve)> {
    let synthetic = |name: &str, shape, origin: [f64; 3], n, noise: DemoNoise, seed| {
        let curve = KnownCurve::new(shape, Vector3::from(origin));
        let mut rng = SplitMix64::new(seed);
        let ds = (0..n)
            .map(|i| demonstrate(&curve, i as u32 + 1, &noise, &mut rng))
            .collect();
        (name.to_string(), ds, curve)
    };
    let mut out = vec![
        synthetic(
            "bent sheet 4 x 200",
            Shape::BentSheet,
            [0.45, -0.3, 0.1],
            4,
            DemoNoise::default(),
            4,
        ),
        synthetic(
            "bent sheet 3, 3 mm",
            Shape::BentSheet,
            [0.5, -0.3, 0.2],
            3,
            DemoNoise {
                sigma: 0.003,
                ..DemoNoise::default()
            },
            11,
        ),
        synthetic(
            "AR letters 3, 1 mm",
            Shape::LettersAr,
            [0.6, 0.0, 0.3],
            3,
            DemoNoise {
                sigma: 0.001,
                planar: true,
                ..DemoNoise::default()
            },
            5,
        ),
        synthetic(
            "bent sheet 2, 4 mm",
            Shape::BentSheet,
            [0.0, 0.0, 0.0],
            2,
            DemoNoise {
                sigma: 0.004,
                ..DemoNoise::default()
            },
            2,
        ),
    ];
    for scene in [
        "scenes/curve_ar_miniature.ron",
        "scenes/curve_sheet_full.ron",
    ] {
        let s = rpar_scene::Scene::load(std::path::Path::new(scene)).expect("scene");
        for (spec, ds, truth) in s.curves {
            let truth = truth.expect("the case studies' traces are of a known curve");
            out.push((format!("{scene} {}", spec.name), ds, truth));
        }
    }
    out
}

/// RMS and largest orthogonal error (m), and the share of samples whose ±2σ band (the band
/// the window draws) reaches the true curve.
fn judged(ds: &[Demo], truth: &KnownCurve) -> (f64, f64, f64) {
    let (c, _) = learn(ds, None, &LearnSettings::default(), &JobControl::none()).expect("learns");
    let samples = c.sample(500);
    let pts: Vec<Vector3<f64>> = samples.iter().map(|s| s.p).collect();
    let m = metrics(&pts, truth);
    let covered = samples
        .iter()
        .filter(|s| truth.distance(&s.p) <= 2.0 * s.sd.norm())
        .count() as f64
        / samples.len() as f64;
    (m.rms, m.max, covered)
}

/// Today's figures: (set, RMS m, max m, coverage).
const TODAY: &[(&str, f64, f64, f64)] = &[
    (
        "bent sheet 4 x 200",
        4.117436183248511e-4,
        1.7860334637425622e-3,
        1.0,
    ),
    (
        "bent sheet 3, 3 mm",
        6.459967148133809e-4,
        2.8928902489963573e-3,
        1.0,
    ),
    (
        "AR letters 3, 1 mm",
        5.540210818424969e-4,
        2.805937600141671e-3,
        0.984,
    ),
    (
        "bent sheet 2, 4 mm",
        1.0664394521734735e-3,
        4.371646571967717e-3,
        1.0,
    ),
    (
        "scenes/curve_ar_miniature.ron ar",
        9.327940695678382e-4,
        4.1865388054193615e-3,
        1.0,
    ),
    (
        "scenes/curve_sheet_full.ron seam",
        3.9707425082349964e-4,
        1.6326774105566687e-3,
        1.0,
    ),
];

#[test]
fn every_set_is_learned_as_accurately_as_on_2026_12_25() {
    for (name, ds, truth) in sets() {
        let (rms, max, covered) = judged(&ds, &truth);
        println!("(\"{name}\", {rms:e}, {max:e}, {covered}),");
        let &(_, rms0, max0, cov0) = TODAY
            .iter()
            .find(|t| t.0 == name)
            .unwrap_or_else(|| panic!("{name}: no figures of 2026-12-25"));
        let slack = |v: f64| (0.02 * v).max(1e-5);
        assert!(
            rms <= rms0 + slack(rms0),
            "{name}: RMS {rms} m against {rms0} m"
        );
        assert!(
            max <= max0 + slack(max0),
            "{name}: max {max} m against {max0} m"
        );
        assert!(
            covered >= cov0 - 0.02,
            "{name}: error bars cover {covered} against {cov0}"
        );
    }
}
