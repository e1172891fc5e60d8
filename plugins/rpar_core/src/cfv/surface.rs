//! The boundary of the union of spheres as a triangle mesh, for drawing: one translucent layer
//! instead of hundreds of overlapping spheres (§3.2's semi-transparent volume, cheap to fill
//! even on a CPU renderer). The field `f(p) = max_i (r_i − |p − c_i|)` (positive inside) is
//! sampled on a grid by splatting each sphere into the samples near it, and its zero level is
//! extracted by marching tetrahedra (six per grid cube, sharing the cube's main diagonal, so the
//! surface has no cracks). Drawing only: validity never uses this mesh.

use nalgebra::Vector3;

use super::Sphere;

/// A triangle soup: three vertices per triangle, outward normals per triangle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceMesh {
    /// Vertex positions (m, base frame).
    pub positions: Vec<[f32; 3]>,
    /// Unit outward normals, one per vertex (the triangle's).
    pub normals: Vec<[f32; 3]>,
}

impl SurfaceMesh {
    /// Number of triangles.
    pub fn triangles(&self) -> usize {
        self.positions.len() / 3
    }
}

/// Most grid samples used; the cell grows to stay under it.
pub const MAX_SAMPLES: usize = 4_000_000;

/// The cube's corners in the order of [`TETS`]: bit 0 is x, bit 1 y, bit 2 z.
const CORNERS: [[usize; 3]; 8] = [
    [0, 0, 0],
    [1, 0, 0],
    [0, 1, 0],
    [1, 1, 0],
    [0, 0, 1],
    [1, 0, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// Six tetrahedra around the diagonal 0–7 (the Kuhn triangulation).
const TETS: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 3, 2, 7],
    [0, 2, 6, 7],
    [0, 6, 4, 7],
    [0, 4, 5, 7],
    [0, 5, 1, 7],
];

/// The union's boundary with grid cell `cell` (m; grown if the grid would exceed
/// [`MAX_SAMPLES`]).
pub fn union_surface(spheres: &[Sphere], cell: f64) -> SurfaceMesh {
    let mut out = SurfaceMesh::default();
    if spheres.is_empty() || !(cell > 0.0 && cell.is_finite()) {
        return out;
    }
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for s in spheres {
        lo = lo.inf(&(s.center - Vector3::repeat(s.radius)));
        hi = hi.sup(&(s.center + Vector3::repeat(s.radius)));
    }
    let mut h = cell;
    let dims = |h: f64| -> [usize; 3] {
        let e = hi - lo;
        [0, 1, 2].map(|k| (e[k] / h).ceil() as usize + 3)
    };
    while dims(h).iter().product::<usize>() > MAX_SAMPLES {
        h *= 1.25;
    }
    let n = dims(h);
    let origin = lo - Vector3::repeat(h);
    let far = -2.0 * h;
    let idx = |i: usize, j: usize, k: usize| (k * n[1] + j) * n[0] + i;
    let mut f = vec![far; n[0] * n[1] * n[2]];
    let at = |i: usize, j: usize, k: usize| origin + Vector3::new(i as f64, j as f64, k as f64) * h;
    // Splat: every sample within r + 2h of a centre gets its exact value there.
    for s in spheres {
        let reach = s.radius + 2.0 * h;
        let a = (s.center - Vector3::repeat(reach) - origin) / h;
        let b = (s.center + Vector3::repeat(reach) - origin) / h;
        let range = |k: usize| {
            let a = a[k].floor().max(0.0) as usize;
            let b = (b[k].ceil().max(0.0) as usize).min(n[k] - 1);
            a..=b
        };
        for k in range(2) {
            for j in range(1) {
                for i in range(0) {
                    let v = s.radius - (at(i, j, k) - s.center).norm();
                    let slot = &mut f[idx(i, j, k)];
                    if v > *slot {
                        *slot = v;
                    }
                }
            }
        }
    }
    for k in 0..n[2] - 1 {
        for j in 0..n[1] - 1 {
            for i in 0..n[0] - 1 {
                let c: [(Vector3<f64>, f64); 8] = CORNERS.map(|o| {
                    let (x, y, z) = (i + o[0], j + o[1], k + o[2]);
                    (at(x, y, z), f[idx(x, y, z)])
                });
                let inside = c.iter().filter(|v| v.1 > 0.0).count();
                if inside == 0 || inside == 8 {
                    continue;
                }
                for t in TETS {
                    tetrahedron(&t.map(|v| c[v]), &mut out);
                }
            }
        }
    }
    out
}

/// The zero crossing on the edge a–b.
fn cross(a: &(Vector3<f64>, f64), b: &(Vector3<f64>, f64)) -> Vector3<f64> {
    let t = a.1 / (a.1 - b.1);
    a.0 + (b.0 - a.0) * t
}

fn push(out: &mut SurfaceMesh, tri: [Vector3<f64>; 3], inside_at: &Vector3<f64>) {
    let mut n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
    let centroid = (tri[0] + tri[1] + tri[2]) / 3.0;
    let order = if n.dot(&(centroid - inside_at)) < 0.0 {
        n = -n;
        [0, 2, 1]
    } else {
        [0, 1, 2]
    };
    let Some(n) = n.try_normalize(1e-18) else {
        return;
    };
    let nf = [n.x as f32, n.y as f32, n.z as f32];
    for o in order {
        let p = tri[o];
        out.positions.push([p.x as f32, p.y as f32, p.z as f32]);
        out.normals.push(nf);
    }
}

fn tetrahedron(v: &[(Vector3<f64>, f64); 4], out: &mut SurfaceMesh) {
    let (ins, outs): (Vec<usize>, Vec<usize>) = (0..4).partition(|&i| v[i].1 > 0.0);
    let inside_mean =
        |ids: &[usize]| ids.iter().map(|&i| v[i].0).sum::<Vector3<f64>>() / ids.len() as f64;
    match ins.len() {
        1 | 3 => {
            // One vertex alone on its side: a triangle around it.
            let (lone, others) = if ins.len() == 1 {
                (ins[0], outs.clone())
            } else {
                (outs[0], ins.clone())
            };
            let tri = [0, 1, 2].map(|k| cross(&v[lone], &v[others[k]]));
            push(out, tri, &inside_mean(&ins));
        }
        2 => {
            let (a, b, c, d) = (ins[0], ins[1], outs[0], outs[1]);
            let p = [
                cross(&v[a], &v[c]),
                cross(&v[a], &v[d]),
                cross(&v[b], &v[d]),
                cross(&v[b], &v[c]),
            ];
            let inside = inside_mean(&ins);
            push(out, [p[0], p[1], p[2]], &inside);
            push(out, [p[0], p[2], p[3]], &inside);
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(c: [f64; 3], r: f64) -> Sphere {
        Sphere {
            center: Vector3::from(c),
            radius: r,
            stroke: 0,
        }
    }

    #[test]
    fn a_sphere_surface_lies_on_the_sphere_and_is_closed() {
        let s = [sphere([0.1, -0.2, 0.3], 0.05)];
        let h = 0.004;
        let m = union_surface(&s, h);
        assert!(m.triangles() > 100);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let p = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let d = p - s[0].center;
            // On the sphere within the grid's interpolation error, normals outward.
            assert!((d.norm() - 0.05).abs() < 0.5 * h, "{}", d.norm());
            let n = Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
            assert!(n.dot(&d.normalize()) > 0.5);
        }
        // Closed and consistently oriented: the divergence theorem gives the enclosed volume
        // (Σ over triangles of (p0 · (p1 × p2)) / 6), close to the ball's.
        let vol: f64 = m
            .positions
            .chunks(3)
            .map(|t| {
                let v = |k: usize| Vector3::new(t[k][0] as f64, t[k][1] as f64, t[k][2] as f64);
                v(0).dot(&v(1).cross(&v(2))) / 6.0
            })
            .sum();
        let ball = 4.0 / 3.0 * std::f64::consts::PI * 0.05f64.powi(3);
        assert!((vol - ball).abs() < 0.03 * ball, "{vol} vs {ball}");
    }

    #[test]
    fn overlapping_spheres_give_one_surface_outside_both() {
        let s = [
            sphere([0.0, 0.0, 0.0], 0.05),
            sphere([0.06, 0.0, 0.0], 0.05),
        ];
        let h = 0.004;
        let m = union_surface(&s, h);
        for p in &m.positions {
            let p = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            // Every vertex is on the union's boundary: on one sphere, not deep inside another.
            let depth = s
                .iter()
                .map(|s| s.radius - (p - s.center).norm())
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(depth.abs() < 0.5 * h, "depth {depth}");
        }
        assert!(union_surface(&[], h).positions.is_empty());
    }
}
