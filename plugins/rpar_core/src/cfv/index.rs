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
        for i in 0..spheres.len() {
            g.insert(i as u32, spheres);
        }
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

    /// Adds sphere `id` (an index into `spheres`) to every cell its ball overlaps.
    pub fn insert(&mut self, id: u32, spheres: &[Sphere]) {
        let s = spheres[id as usize];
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
                    if d.norm_squared() > s.radius * s.radius {
                        continue;
                    }
                    let depth = |j: u32| {
                        let t = spheres[j as usize];
                        t.radius - (t.center - c).norm()
                    };
                    let list = self.cells.entry(pack(key)).or_default();
                    let mine = depth(id);
                    let at = list.partition_point(|&j| depth(j) >= mine);
                    list.insert(at, id);
                }
            }
        }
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
