//! The spatial index of a CFV: a hashed uniform grid whose cells list every sphere that overlaps
//! them, sorted by how deep the cell centre lies inside each sphere, so that a containment query
//! usually accepts on its first candidate.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::Vector3;

use super::Sphere;

/// A one-multiply hasher for the packed cell keys (they are already well spread).
#[derive(Default)]
pub struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ u64::from(b)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (v ^ (v >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        self.0 ^= self.0 >> 32;
    }
}

type CellMap = HashMap<u64, Vec<u32>, BuildHasherDefault<CellHasher>>;

/// The cell edge as a fraction of the median sphere radius. In a painted CFV every point lies in
/// many spheres; smaller cells list fewer of them, so a box that no single sphere holds scans a
/// shorter list (the 10k-sphere check: 9.3 µs at 1, 4.6 µs at 0.33), for about ten times the
/// entries. The decisions do not depend on it: a sphere that holds a box holds its centre and
/// overlaps the centre's cell.
pub const CELL_PER_RADIUS: f64 = 0.33;

/// The grid: cell edge `cell` (m); each cell's list holds sphere indices.
#[derive(Clone, Debug)]
pub struct SphereGrid {
    cell: f64,
    inv: f64,
    cells: CellMap,
}

/// `⌊x⌋` as an integer without a libm call (baseline x86-64 has no rounding instruction).
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t - 1 } else { t }
}

fn pack(i: [i64; 3]) -> u64 {
    const M: i64 = (1 << 21) - 1;
    (((i[0] & M) as u64) << 42) | (((i[1] & M) as u64) << 21) | ((i[2] & M) as u64)
}

/// The cell index [`pack`] packed, for indices within ±2²⁰ cells (20 km at 2 cm cells).
fn unpack(k: u64) -> [i64; 3] {
    let one = |v: u64| {
        let x = (v & ((1 << 21) - 1)) as i64;
        if x >= 1 << 20 { x - (1 << 21) } else { x }
    };
    [one(k >> 42), one(k >> 21), one(k)]
}

/// How deep `c` lies inside `s` (negative outside).
fn depth_at(s: &Sphere, c: &Vector3<f64>) -> f64 {
    s.radius - (s.center - c).norm()
}

impl SphereGrid {
    /// An empty grid with the given cell edge (clamped to at least 1 mm).
    pub fn new(cell: f64) -> Self {
        let cell = if cell.is_finite() {
            cell.max(1e-3)
        } else {
            0.05
        };
        Self {
            cell,
            inv: 1.0 / cell,
            cells: CellMap::default(),
        }
    }

    /// A grid over `spheres`, with the cell edge [`CELL_PER_RADIUS`] times their median radius.
    pub fn build(spheres: &[Sphere]) -> Self {
        let mut radii: Vec<f64> = spheres.iter().map(|s| s.radius).collect();
        radii.sort_by(f64::total_cmp);
        let cell = radii.get(radii.len() / 2).copied().unwrap_or(0.05) * CELL_PER_RADIUS;
        let mut g = Self::new(cell);
        // Each sphere listed in its cells, then each list sorted once: the lists `insert` would
        // build one sphere at a time (a stable sort keeps equal depths in index order, as
        // `insert` places a sphere after those as deep), without its shifting of long lists
        // (the CFV benchmark's test-mode run, which builds volumes up to 100k spheres, took
        // 5.0 s that way and 2.3 s this way).
        let mut cells = CellMap::default();
        for (i, s) in spheres.iter().enumerate() {
            g.each_cell(s, |key, _| {
                cells.entry(pack(key)).or_default().push(i as u32)
            });
        }
        let mut depths: Vec<(f64, u32)> = Vec::new();
        for (&key, list) in &mut cells {
            let c = g.centre_of(unpack(key));
            depths.clear();
            depths.extend(
                list.iter()
                    .map(|&j| (depth_at(&spheres[j as usize], &c), j)),
            );
            depths.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(std::cmp::Ordering::Equal));
            list.clear();
            list.extend(depths.iter().map(|d| d.1));
        }
        g.cells = cells;
        g
    }

    /// The cell edge (m).
    pub fn cell(&self) -> f64 {
        self.cell
    }

    fn index_of(&self, p: &Vector3<f64>) -> [i64; 3] {
        [
            floor_i64(p.x * self.inv),
            floor_i64(p.y * self.inv),
            floor_i64(p.z * self.inv),
        ]
    }

    fn centre_of(&self, i: [i64; 3]) -> Vector3<f64> {
        Vector3::new(
            (i[0] as f64 + 0.5) * self.cell,
            (i[1] as f64 + 0.5) * self.cell,
            (i[2] as f64 + 0.5) * self.cell,
        )
    }

    /// Calls `f` with the index and centre of every cell the ball of `s` overlaps.
    fn each_cell(&self, s: &Sphere, mut f: impl FnMut([i64; 3], Vector3<f64>)) {
        let lo = self.index_of(&(s.center - Vector3::repeat(s.radius)));
        let hi = self.index_of(&(s.center + Vector3::repeat(s.radius)));
        let half = self.cell * 0.5;
        for ix in lo[0]..=hi[0] {
            for iy in lo[1]..=hi[1] {
                for iz in lo[2]..=hi[2] {
                    let key = [ix, iy, iz];
                    let c = self.centre_of(key);
                    // Ball–cell overlap: distance from the centre to the cell box.
                    let d = (s.center - c).map(|v| (v.abs() - half).max(0.0));
                    if d.norm_squared() <= s.radius * s.radius {
                        f(key, c);
                    }
                }
            }
        }
    }

    /// Adds sphere `id` (an index into `spheres`) to every cell its ball overlaps.
    pub fn insert(&mut self, id: u32, spheres: &[Sphere]) {
        let s = spheres[id as usize];
        let mut cells = std::mem::take(&mut self.cells);
        self.each_cell(&s, |key, c| {
            let list = cells.entry(pack(key)).or_default();
            let mine = depth_at(&s, &c);
            let at = list.partition_point(|&j| depth_at(&spheres[j as usize], &c) >= mine);
            list.insert(at, id);
        });
        self.cells = cells;
    }

    /// The spheres overlapping the cell that holds `p`, deepest at the cell centre first. Every
    /// sphere that contains `p` is among them.
    pub fn candidates(&self, p: &Vector3<f64>) -> &[u32] {
        self.cells
            .get(&pack(self.index_of(p)))
            .map_or(&[], Vec::as_slice)
    }

    /// A lookup that remembers its last cell: the boxes of one containment check are
    /// neighbours, and most fall in the cell of the one before.
    pub fn lookup(&self) -> Lookup<'_> {
        Lookup {
            grid: self,
            corner: [f64::NAN; 3],
            list: &[],
        }
    }

    /// Number of (cell, sphere) entries, for memory reports.
    pub fn entries(&self) -> usize {
        self.cells.values().map(Vec::len).sum()
    }
}

/// [`SphereGrid::candidates`] with the last cell remembered.
pub struct Lookup<'a> {
    grid: &'a SphereGrid,
    /// The remembered cell's index as floats (NaN: none yet).
    corner: [f64; 3],
    list: &'a [u32],
}

impl<'a> Lookup<'a> {
    /// The candidates of `p`'s cell (as [`SphereGrid::candidates`]). A point in the remembered
    /// cell is recognised without the float-to-integer conversions: `⌊x⌋ = i` exactly when
    /// `i ≤ x < i + 1`, for the same `x = p·(1/cell)` that the index is computed from.
    pub fn at(&mut self, p: &Vector3<f64>) -> &'a [u32] {
        let l = p * self.grid.inv;
        let c = &self.corner;
        if c[0] <= l.x
            && l.x < c[0] + 1.0
            && c[1] <= l.y
            && l.y < c[1] + 1.0
            && c[2] <= l.z
            && l.z < c[2] + 1.0
        {
            return self.list;
        }
        let i = self.grid.index_of(p);
        self.corner = i.map(|v| v as f64);
        self.list = self.grid.cells.get(&pack(i)).map_or(&[], Vec::as_slice);
        self.list
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn unpack_undoes_pack() {
        let mut rng = SplitMix64::new(4);
        for _ in 0..10_000 {
            let k = [0; 3].map(|_| (rng.next_u64() % (1 << 21)) as i64 - (1 << 20));
            assert_eq!(unpack(pack(k)), k);
        }
    }

    /// `build` gives every cell the list that inserting the spheres one at a time gives, in the
    /// same order: on a dense painting, with equal radii and coincident centres (equal depths),
    /// and with spheres of mixed sizes either side of the origin.
    #[test]
    fn building_at_once_lists_what_inserting_one_by_one_does() {
        let mut rng = SplitMix64::new(9);
        let mut spheres = Vec::new();
        for i in 0..1500 {
            let c = Vector3::new(
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
                rng.range(-0.1, 0.4),
            );
            let r = if i % 3 == 0 {
                0.06
            } else {
                rng.range(0.02, 0.12)
            };
            spheres.push(Sphere {
                center: c,
                radius: r,
                stroke: 0,
            });
            if i % 50 == 0 {
                spheres.push(Sphere {
                    center: c,
                    radius: r,
                    stroke: 1,
                });
            }
        }
        let built = SphereGrid::build(&spheres);
        let mut one_by_one = SphereGrid::new(built.cell());
        for i in 0..spheres.len() {
            one_by_one.insert(i as u32, &spheres);
        }
        assert_eq!(built.cells.len(), one_by_one.cells.len());
        for (k, list) in &one_by_one.cells {
            assert_eq!(built.cells.get(k), Some(list), "cell {:?}", unpack(*k));
        }
    }
}
