//! Quality numbers of a CFV. The paper judges a CFV by how compact and regular it is; each number
//! here is defined in its doc line.

use nalgebra::Vector3;
use serde::Serialize;

use super::{Cfv, Sphere};

/// A volume with rigorous bounds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VolumeEstimate {
    /// Boxes certainly inside plus, at the finest level, the undecided boxes whose centre is
    /// inside (the midpoint rule) (m³).
    pub estimate: f64,
    /// A volume certainly inside the union (m³).
    pub lower: f64,
    /// A volume certainly containing the union (m³).
    pub upper: f64,
    /// The larger distance from `estimate` to a bound: the true volume is within this of
    /// `estimate` (m³).
    pub error_bound: f64,
}

/// The quality numbers of a CFV.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CfvQuality {
    /// Number of spheres.
    pub sphere_count: usize,
    /// Distinct radii (to 0.1 mm) with their sphere counts.
    pub radii: Vec<(f64, usize)>,
    /// Volume of the union of spheres, by octree classification of boxes as certainly inside one
    /// sphere, certainly outside all, or undecided at the finest level: `lower` counts the
    /// first, `upper` adds the undecided, so the true volume is always between them.
    pub union_volume: VolumeEstimate,
    /// Sum of the sphere volumes (m³); `union / sum` shows how much the spheres overlap.
    pub sum_of_sphere_volumes: f64,
    /// Axis-aligned bounding box of the union: `(min, max)` (m, base frame).
    pub bounding_box: ([f64; 3], [f64; 3]),
    /// `union volume / bounding-box volume` (compactness against the box).
    pub bbox_fill: f64,
    /// Volume of the convex hull of the union's support points in 1000 evenly spread directions
    /// (m³): a polyhedron inside the union's hull that approaches it (within about 1% here).
    pub hull_volume: f64,
    /// `union volume / hull volume` (compactness against the hull; 1 for a convex union).
    pub hull_fill: f64,
    /// Surface area of the union (m²): each sphere's area times the fraction of evenly spread
    /// sample points on it that no other sphere covers.
    pub surface_area: f64,
    /// Sphericity `π^(1/3)·(6V)^(2/3) / A`: 1 for a single ball, smaller for rougher or more
    /// elongated volumes (regularity).
    pub sphericity: f64,
}

/// `n` evenly spread unit vectors (a Fibonacci lattice on the sphere).
pub fn fibonacci_directions(n: usize) -> Vec<Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let t = golden * i as f64;
            Vector3::new(r * t.cos(), r * t.sin(), z)
        })
        .collect()
}

/// Union-volume bounds by octree classification down to boxes of edge `min_edge`.
pub fn union_volume(spheres: &[Sphere], min_edge: f64) -> VolumeEstimate {
    if spheres.is_empty() {
        return VolumeEstimate {
            estimate: 0.0,
            lower: 0.0,
            upper: 0.0,
            error_bound: 0.0,
        };
    }
    let (lo, hi) = bounds(spheres);
    let c = (lo + hi) * 0.5;
    let h = Vector3::repeat(((hi - lo) * 0.5).max() + 1e-12);
    let all: Vec<u32> = (0..spheres.len() as u32).collect();
    let (mut inside, mut undecided, mut midpoint) = (0.0, 0.0, 0.0);
    let mut stack = vec![(c, h, all)];
    while let Some((c, h, cand)) = stack.pop() {
        let vol = 8.0 * h.x * h.y * h.z;
        // Spheres meeting the box.
        let meets: Vec<u32> = cand
            .into_iter()
            .filter(|&i| {
                let s = &spheres[i as usize];
                let d = (s.center - c).map(|v| (v.abs()).max(0.0));
                let g = Vector3::new(
                    (d.x - h.x).max(0.0),
                    (d.y - h.y).max(0.0),
                    (d.z - h.z).max(0.0),
                );
                g.norm_squared() <= s.radius * s.radius
            })
            .collect();
        if meets.is_empty() {
            continue;
        }
        // Inside one sphere: every corner inside it (a ball is convex).
        let inside_one = meets.iter().any(|&i| {
            let s = &spheres[i as usize];
            let far = (s.center - c).map(f64::abs) + h;
            far.norm_squared() <= s.radius * s.radius
        });
        if inside_one {
            inside += vol;
            continue;
        }
        if 2.0 * h.max() <= min_edge {
            undecided += vol;
            // Midpoint rule for the estimate: the box counts if its centre is inside.
            if meets
                .iter()
                .any(|&i| (spheres[i as usize].center - c).norm() <= spheres[i as usize].radius)
            {
                midpoint += vol;
            }
            continue;
        }
        let hh = h * 0.5;
        for dx in [-1.0, 1.0] {
            for dy in [-1.0, 1.0] {
                for dz in [-1.0, 1.0] {
                    let cc = c + Vector3::new(dx * hh.x, dy * hh.y, dz * hh.z);
                    stack.push((cc, hh, meets.clone()));
                }
            }
        }
    }
    let (lower, upper) = (inside, inside + undecided);
    let estimate = inside + midpoint;
    VolumeEstimate {
        estimate,
        lower,
        upper,
        error_bound: (estimate - lower).max(upper - estimate),
    }
}

fn bounds(spheres: &[Sphere]) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for s in spheres {
        lo = lo.inf(&(s.center - Vector3::repeat(s.radius)));
        hi = hi.sup(&(s.center + Vector3::repeat(s.radius)));
    }
    (lo, hi)
}

impl Cfv {
    /// The default resolution of [`Cfv::quality`]: a twentieth of the median sphere radius.
    pub fn default_quality_edge(&self) -> f64 {
        let mut r: Vec<f64> = self.spheres().iter().map(|s| s.radius).collect();
        r.sort_by(f64::total_cmp);
        r.get(r.len() / 2).map_or(0.005, |m| m / 20.0)
    }

    /// The quality numbers, with the union volume resolved to boxes of edge `min_edge` (m).
    pub fn quality(&self, min_edge: f64) -> CfvQuality {
        let spheres = self.spheres();
        let vol = union_volume(spheres, min_edge);
        let sum: f64 = spheres
            .iter()
            .map(|s| 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3))
            .sum();
        let (lo, hi) = if spheres.is_empty() {
            (Vector3::zeros(), Vector3::zeros())
        } else {
            bounds(spheres)
        };
        let ext = hi - lo;
        let bbox_vol = ext.x * ext.y * ext.z;
        let dirs = fibonacci_directions(256);
        let mut area = 0.0;
        for (i, s) in spheres.iter().enumerate() {
            let exposed = dirs
                .iter()
                .filter(|d| {
                    let p = s.center + *d * s.radius;
                    !self.grid().candidates(&p).iter().any(|&j| {
                        j as usize != i && {
                            let t = &spheres[j as usize];
                            (t.center - p).norm() < t.radius
                        }
                    })
                })
                .count();
            area += 4.0 * std::f64::consts::PI * s.radius * s.radius * exposed as f64
                / dirs.len() as f64;
        }
        // The union's support point in each of many directions lies on its convex hull; their
        // hull approaches it from inside.
        let hull_pts: Vec<parry3d::math::Point<f32>> = if spheres.is_empty() {
            Vec::new()
        } else {
            fibonacci_directions(1000)
                .iter()
                .map(|d| {
                    let best = spheres
                        .iter()
                        .max_by(|a, b| {
                            (a.center.dot(d) + a.radius).total_cmp(&(b.center.dot(d) + b.radius))
                        })
                        .map_or(Vector3::zeros(), |s| s.center + d * s.radius);
                    parry3d::math::Point::new(best.x as f32, best.y as f32, best.z as f32)
                })
                .collect()
        };
        let hull_volume = hull_volume(&hull_pts);
        let mut radii: Vec<(f64, usize)> = Vec::new();
        for s in spheres {
            let r = (s.radius * 1e4).round() / 1e4;
            match radii.iter_mut().find(|(x, _)| (*x - r).abs() < 1e-9) {
                Some(e) => e.1 += 1,
                None => radii.push((r, 1)),
            }
        }
        radii.sort_by(|a, b| a.0.total_cmp(&b.0));
        let v = vol.estimate;
        CfvQuality {
            sphere_count: spheres.len(),
            radii,
            union_volume: vol,
            sum_of_sphere_volumes: sum,
            bounding_box: (lo.into(), hi.into()),
            bbox_fill: if bbox_vol > 0.0 { v / bbox_vol } else { 0.0 },
            hull_volume,
            hull_fill: if hull_volume > 0.0 {
                v / hull_volume
            } else {
                0.0
            },
            surface_area: area,
            sphericity: if area > 0.0 {
                std::f64::consts::PI.cbrt() * (6.0 * v).powf(2.0 / 3.0) / area
            } else {
                0.0
            },
        }
    }
}

/// Volume of the convex hull of `points` (divergence theorem over the hull's triangles).
fn hull_volume(points: &[parry3d::math::Point<f32>]) -> f64 {
    if points.len() < 4 {
        return 0.0;
    }
    let (verts, tris) = parry3d::transformation::convex_hull(points);
    if tris.is_empty() {
        return 0.0;
    }
    let v = |i: u32| {
        let p = verts[i as usize];
        Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z))
    };
    let o = v(tris[0][0]);
    tris.iter()
        .map(|t| (v(t[0]) - o).dot(&(v(t[1]) - o).cross(&(v(t[2]) - o))) / 6.0)
        .sum::<f64>()
        .abs()
}
