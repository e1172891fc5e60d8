//! Demonstrations of a curve: traces of the probe tip in the base frame, their checks, the
//! polyline the user picks (or one built from the traces) and the initial parameterisation of
//! §4.2: each point gets `t` = the normalised arc length of its closest location on the polyline.

use nalgebra::Vector3;
use serde::Serialize;

/// One trace of the curve, points in trace order (m, base frame).
#[derive(Clone, Debug, PartialEq)]
pub struct Demo {
    /// Demonstration id.
    pub id: u32,
    /// Points in trace order.
    pub points: Vec<Vector3<f64>>,
}

/// A demonstration left out, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rejection {
    /// Demonstration id.
    pub demo: u32,
    /// The reason, for the user.
    pub reason: String,
}

/// The point of segment `a → b` nearest to `p`: `(fraction along the segment, squared distance)`.
pub fn closest_on_segment(a: &Vector3<f64>, b: &Vector3<f64>, p: &Vector3<f64>) -> (f64, f64) {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let u = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (u, (a + ab * u - p).norm_squared())
}

/// Closest location on a polyline: `(normalised arc length, distance)`.
pub fn project_on_polyline(
    poly: &[Vector3<f64>],
    cumulative: &[f64],
    p: &Vector3<f64>,
) -> (f64, f64) {
    let total = cumulative.last().copied().unwrap_or(0.0).max(1e-12);
    let mut best = (0.0, f64::INFINITY);
    for i in 0..poly.len().saturating_sub(1) {
        let (u, d2) = closest_on_segment(&poly[i], &poly[i + 1], p);
        let d = d2.sqrt();
        if d < best.1 {
            best = (
                (cumulative[i] + u * (cumulative[i + 1] - cumulative[i])) / total,
                d,
            );
        }
    }
    best
}

/// Cumulative arc length at each polyline vertex.
pub fn cumulative_length(poly: &[Vector3<f64>]) -> Vec<f64> {
    let mut c = Vec::with_capacity(poly.len());
    let mut s = 0.0;
    for (i, p) in poly.iter().enumerate() {
        if i > 0 {
            s += (p - poly[i - 1]).norm();
        }
        c.push(s);
    }
    c
}

/// Where arc length `s` falls in a cumulative-length table: the segment index (searched forward
/// from `*seg`, which is updated, for increasing `s`) and the fraction along it.
pub fn locate(cumulative: &[f64], s: f64, seg: &mut usize) -> f64 {
    while *seg + 2 < cumulative.len() && cumulative[*seg + 1] < s {
        *seg += 1;
    }
    let l = cumulative[*seg + 1] - cumulative[*seg];
    if l > 0.0 {
        ((s - cumulative[*seg]) / l).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Resamples a polyline to `n` points evenly spaced in arc length.
pub fn resample(poly: &[Vector3<f64>], n: usize) -> Vec<Vector3<f64>> {
    let c = cumulative_length(poly);
    let total = c.last().copied().unwrap_or(0.0);
    if poly.len() < 2 || total <= 0.0 {
        return poly.to_vec();
    }
    let mut out = Vec::with_capacity(n);
    let mut seg = 0;
    for i in 0..n {
        let s = total * i as f64 / (n - 1).max(1) as f64;
        let u = locate(&c, s, &mut seg);
        out.push(poly[seg] + (poly[seg + 1] - poly[seg]) * u);
    }
    out
}

/// A polyline built from the demonstrations when the user picked none: the longest trace (the
/// first of equals),
/// median-filtered over 5 points (which removes isolated outliers) and resampled to `n` points
/// evenly spaced in arc length.
pub fn polyline_from_demos(demos: &[Demo], n: usize) -> Option<(Vec<Vector3<f64>>, String)> {
    let most = demos.iter().map(|d| d.points.len()).max()?;
    let d = demos.iter().find(|d| d.points.len() == most)?;
    let p = &d.points;
    if p.len() < 2 {
        return None;
    }
    let filtered: Vec<Vector3<f64>> = (0..p.len())
        .map(|i| {
            let lo = i.saturating_sub(2);
            let hi = (i + 3).min(p.len());
            Vector3::from_fn(|k, _| {
                let mut v: Vec<f64> = p[lo..hi].iter().map(|q| q[k]).collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            })
        })
        .collect();
    let how = format!(
        "built from demonstration {} ({} points): median-filtered over 5 points, resampled to {n} points evenly spaced in arc length",
        d.id,
        p.len()
    );
    Some((resample(&filtered, n), how))
}

/// The columns of a demonstrations CSV: the trace's id, then the point (m, base frame).
pub const DEMO_COLUMNS: [&str; 4] = ["demo", "x", "y", "z"];

/// Reads a demonstrations CSV ([`DEMO_COLUMNS`], one row per point in trace order) into one
/// [`Demo`] per id, in id order.
pub fn read_demos(path: &std::path::Path) -> Result<Vec<Demo>, crate::io::CsvError> {
    let rows = crate::io::read_csv(path, &DEMO_COLUMNS)?;
    let mut by_id: std::collections::BTreeMap<u32, Vec<Vector3<f64>>> =
        std::collections::BTreeMap::new();
    for (line, r) in &rows {
        if r[0].fract() != 0.0 || r[0] < 0.0 || r[0] > f64::from(u32::MAX) {
            return Err(crate::io::CsvError {
                path: path.display().to_string(),
                line: *line,
                message: "column demo: expected a whole number ≥ 0".into(),
            });
        }
        by_id
            .entry(r[0] as u32)
            .or_default()
            .push(Vector3::new(r[1], r[2], r[3]));
    }
    Ok(by_id
        .into_iter()
        .map(|(id, points)| Demo { id, points })
        .collect())
}
