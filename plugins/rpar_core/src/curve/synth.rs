//! Synthetic demonstrations from known curves, for tests and demos — noise, uneven speed,
//! outliers and partial traces — and metrics of a learned curve against the truth.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::demo::{Demo, closest_on_segment, cumulative_length};
use crate::rng::SplitMix64;

/// A known curve, densely sampled and parameterised by normalised arc length.
#[derive(Clone, Debug)]
pub struct KnownCurve {
    points: Vec<Vector3<f64>>,
    cumulative: Vec<f64>,
}

/// The analytic shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// The planar letters "AR" of the miniature case study (Fig. 16), 10 cm tall, in z = 0.
    LettersAr,
    /// A 3D seam across a bent sheet of metal (Figs. 17–19): 60 cm long.
    BentSheet,
}

fn catmull_rom(ctrl: &[Vector3<f64>], per_segment: usize) -> Vec<Vector3<f64>> {
    let n = ctrl.len();
    let get = |i: isize| ctrl[i.clamp(0, n as isize - 1) as usize];
    let mut out = Vec::new();
    for i in 0..n - 1 {
        let (p0, p1, p2, p3) = (
            get(i as isize - 1),
            get(i as isize),
            get(i as isize + 1),
            get(i as isize + 2),
        );
        for k in 0..per_segment {
            let u = k as f64 / per_segment as f64;
            let (u2, u3) = (u * u, u * u * u);
            out.push(
                (p1 * 2.0
                    + (p2 - p0) * u
                    + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * u2
                    + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * u3)
                    * 0.5,
            );
        }
    }
    out.push(ctrl[n - 1]);
    out
}

impl KnownCurve {
    /// A densely sampled analytic shape, placed by `origin` (m, base frame).
    pub fn new(shape: Shape, origin: Vector3<f64>) -> Self {
        let pts: Vec<Vector3<f64>> = match shape {
            Shape::LettersAr => {
                let s = 0.1;
                let c = [
                    (0.0, 0.0),
                    (0.12, 0.5),
                    (0.25, 1.0),
                    (0.38, 0.5),
                    (0.5, 0.0),
                    (0.6, 0.15),
                    (0.62, 0.6),
                    (0.65, 1.0),
                    (0.85, 0.95),
                    (0.92, 0.75),
                    (0.8, 0.55),
                    (0.66, 0.5),
                    (0.82, 0.3),
                    (1.0, 0.0),
                ];
                let ctrl: Vec<Vector3<f64>> = c
                    .iter()
                    .map(|&(x, y)| Vector3::new(x * s, y * s, 0.0))
                    .collect();
                catmull_rom(&ctrl, 60)
            }
            Shape::BentSheet => (0..=2000)
                .map(|i| {
                    let u = i as f64 / 2000.0;
                    Vector3::new(
                        0.6 * u,
                        0.08 * (std::f64::consts::TAU * 1.2 * u).sin(),
                        0.12 * (2.0 * u - 1.0).powi(2),
                    )
                })
                .collect(),
        };
        let points: Vec<Vector3<f64>> = pts.into_iter().map(|p| p + origin).collect();
        let cumulative = cumulative_length(&points);
        Self { points, cumulative }
    }

    /// The same seam turned by `yaw` (rad) about the vertical through its origin point `pivot`.
    pub fn turned(&self, pivot: &Vector3<f64>, yaw: f64) -> Self {
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let points: Vec<Vector3<f64>> = self
            .points
            .iter()
            .map(|p| pivot + r * (p - pivot))
            .collect();
        Self {
            cumulative: cumulative_length(&points),
            points,
        }
    }

    /// Length (m).
    pub fn length(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// The point at normalised arc length `u ∈ [0, 1]`.
    pub fn at(&self, u: f64) -> Vector3<f64> {
        let s = u.clamp(0.0, 1.0) * self.length();
        let i = self
            .cumulative
            .partition_point(|&c| c < s)
            .clamp(1, self.points.len() - 1);
        let (c0, c1) = (self.cumulative[i - 1], self.cumulative[i]);
        let f = if c1 > c0 { (s - c0) / (c1 - c0) } else { 0.0 };
        self.points[i - 1] + (self.points[i] - self.points[i - 1]) * f
    }

    /// Distance from `p` to the curve (m).
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        let mut best = f64::INFINITY;
        for w in self.points.windows(2) {
            best = best.min(closest_on_segment(&w[0], &w[1], p).1);
        }
        best.sqrt()
    }

    /// The first and last points.
    pub fn ends(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.points[0], self.points[self.points.len() - 1])
    }
}

/// How a synthetic demonstration deviates from the truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemoNoise {
    /// Points per trace.
    pub points: usize,
    /// Gaussian noise per axis (m).
    pub sigma: f64,
    /// Speed variation: the trace's progress is `τ + a·sin(2πτ)/(2π)` with `a` in `[0, 1)`.
    pub uneven: f64,
    /// Fraction of points replaced by gross outliers (`±20σ`).
    pub outliers: f64,
    /// Fractions of the curve where the trace starts and ends.
    pub span: (f64, f64),
    /// Keep the trace in a plane `z = const` (planar shapes).
    pub planar: bool,
}

impl Default for DemoNoise {
    fn default() -> Self {
        Self {
            points: 200,
            sigma: 0.002,
            uneven: 0.5,
            outliers: 0.0,
            span: (0.0, 1.0),
            planar: false,
        }
    }
}

/// A synthetic trace of `curve`.
pub fn demonstrate(curve: &KnownCurve, id: u32, noise: &DemoNoise, rng: &mut SplitMix64) -> Demo {
    let n = noise.points.max(2);
    let phase = rng.range(0.0, std::f64::consts::TAU);
    let points = (0..n)
        .map(|i| {
            let tau = i as f64 / (n - 1) as f64;
            let warp = tau
                + noise.uneven.clamp(0.0, 0.99)
                    * ((std::f64::consts::TAU * tau + phase).sin() - phase.sin())
                    / std::f64::consts::TAU;
            let u = noise.span.0 + (noise.span.1 - noise.span.0) * warp.clamp(0.0, 1.0);
            let mut p = curve.at(u);
            let outlier = rng.unit() < noise.outliers;
            let s = if outlier {
                20.0 * noise.sigma
            } else {
                noise.sigma
            };
            p += Vector3::new(
                rng.normal(),
                rng.normal(),
                if noise.planar { 0.0 } else { rng.normal() },
            ) * s;
            p
        })
        .collect();
    Demo { id, points }
}

/// A learned curve against the truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurveMetrics {
    /// RMS orthogonal distance from the learned curve to the true one (m).
    pub rms: f64,
    /// Maximum orthogonal distance (m).
    pub max: f64,
    /// Distances between the learned curve's ends and the true ends (m).
    pub end_gaps: (f64, f64),
}

/// Metrics of `samples` (a densely sampled learned curve, start to end) against `truth`.
pub fn metrics(samples: &[Vector3<f64>], truth: &KnownCurve) -> CurveMetrics {
    let d: Vec<f64> = samples.iter().map(|p| truth.distance(p)).collect();
    let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len().max(1) as f64).sqrt();
    let max = d.iter().copied().fold(0.0, f64::max);
    let (a, b) = truth.ends();
    let end_gaps = match (samples.first(), samples.last()) {
        (Some(s), Some(e)) => ((s - a).norm(), (e - b).norm()),
        _ => (f64::INFINITY, f64::INFINITY),
    };
    CurveMetrics { rms, max, end_gaps }
}
