//! The CFV's own way to the goal, for a search whose dist-to-goal ranking leads it into a
//! pocket. The user paints the free space the end-effector may use; where that space bends (the
//! KR 6 on Fig. 15 must lift its tool 0.26 m over unpainted space that the straight joint move
//! runs through), the joint distance points at the wall and the beam circles there for
//! thousands of iterations (BENCHMARKS.md).
//!
//! A [`Guide`] is the length of the shortest chain of sphere centres through the CFV from a
//! point to the goal's end-effector centre: Dijkstra over the spheres, two joined when they
//! overlap, from those that hold the goal's centre. At a point it is the least `|p − c| + G(c)`
//! over the spheres that hold it. The chain runs through the spheres' centres, the middle of
//! what was painted, where the end-effector fits; a shortest way through the volume itself
//! hugs the walls, where it does not (measured on twelve paintings of the grid: a cell grid's
//! way left 11 legs of 176 over 300 ms, the chain none). It ranks candidates only: a
//! configuration is kept or refused by the validity check alone, so the guide cannot make a path
//! invalid, only find one sooner or later.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use nalgebra::{Point3, Vector3};

use crate::cfv::{Cfv, Sphere};
use crate::robot::Joints;
use crate::validity::{Validator, part_pose};

/// The rpar default weight of the guide: radians of ranking for each reach of the
/// end-effector's way to the goal. Large, so that the way through the CFV leads and the joint
/// distance decides where the way does not (near the goal); measured on the grid of
/// `tests/suite/grid.rs`, 16 and 32 bound every leg, 64 leads the KR 6 astray near the table.
pub const GUIDE_WEIGHT: f64 = 32.0;

/// The shortest way (m) through the CFV to one point, by sphere.
#[derive(Clone, Debug)]
pub struct Guide {
    /// Each sphere's way to the goal point (infinite when no chain of overlapping spheres
    /// reaches it).
    to_goal: Vec<f64>,
    /// Radians of ranking a metre.
    weight: f64,
}

/// A min-heap entry: distance, sphere.
#[derive(PartialEq)]
struct Entry(f64, u32);

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

fn bin_of(p: &Vector3<f64>, cell: f64) -> [i64; 3] {
    [0, 1, 2].map(|k| (p[k] / cell).floor() as i64)
}

/// Sphere centres hashed into cells of `cell` metres.
fn bins(spheres: &[Sphere], cell: f64) -> HashMap<[i64; 3], Vec<u32>> {
    let mut m: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, s) in spheres.iter().enumerate() {
        m.entry(bin_of(&s.center, cell)).or_default().push(i as u32);
    }
    m
}

impl Guide {
    /// The guide to `goal` (a point in B) through `cfv`, ranked at `weight` radians a metre.
    ///
    /// Each sphere is joined to the overlapping spheres whose centres lie in its cell or the 26
    /// around it, cells as wide as the largest radius: every sphere within that radius, which
    /// in a painting (samples closer than a radius apart) chains every stroke; a dense
    /// painting's farther overlaps add nothing a chain of nearer ones does not.
    pub fn new(cfv: &Cfv, goal: &Vector3<f64>, weight: f64) -> Self {
        let spheres = cfv.spheres();
        let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let cell = r_max.max(1e-3);
        let bins = bins(spheres, cell);
        let mut to_goal = vec![f64::INFINITY; spheres.len()];
        let mut heap = BinaryHeap::new();
        for (i, s) in spheres.iter().enumerate() {
            let d = (s.center - goal).norm();
            if d <= s.radius {
                to_goal[i] = d;
                heap.push(Entry(d, i as u32));
            }
        }
        while let Some(Entry(d, i)) = heap.pop() {
            if d > to_goal[i as usize] {
                continue;
            }
            let s = spheres[i as usize];
            let b = bin_of(&s.center, cell);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(list) = bins.get(&[b[0] + dx, b[1] + dy, b[2] + dz]) else {
                            continue;
                        };
                        for &j in list {
                            let t = &spheres[j as usize];
                            let hop = (t.center - s.center).norm();
                            if hop < s.radius + t.radius && d + hop < to_goal[j as usize] {
                                to_goal[j as usize] = d + hop;
                                heap.push(Entry(d + hop, j));
                            }
                        }
                    }
                }
            }
        }
        Self { to_goal, weight }
    }

    /// The way (m) from `p` to the goal point; infinite outside the CFV or where no chain of
    /// spheres reaches the goal.
    pub fn distance(&self, cfv: &Cfv, p: &Vector3<f64>) -> f64 {
        let spheres = cfv.spheres();
        // Every sphere that holds `p` is among its grid cell's candidates.
        cfv.grid()
            .candidates(p)
            .iter()
            .filter_map(|&i| {
                let s = &spheres[i as usize];
                let d = (s.center - p).norm();
                (d <= s.radius).then(|| {
                    d + self
                        .to_goal
                        .get(i as usize)
                        .copied()
                        .unwrap_or(f64::INFINITY)
                })
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The guide for `validator`'s end-effector to reach its centre at `goal`, at `weight`
    /// radians for each reach of the robot.
    pub fn to_configuration(validator: &Validator, goal: &Joints, weight: f64) -> Self {
        let centre = ee_centre(validator, goal);
        let reach = validator.robot().reach().max(0.1);
        Self::new(validator.cfv(), &centre, weight / reach)
    }

    /// The ranking's term for configuration `q`: the weight times the end-effector centre's way
    /// to the goal (a large finite value where it has none, so that rankings stay ordered).
    pub fn term(&self, validator: &Validator, q: &Joints) -> f64 {
        let d = self.distance(validator.cfv(), &ee_centre(validator, q));
        self.weight * if d.is_finite() { d } else { 1e3 }
    }
}

/// The centre of the end-effector's part at `q` (of the tool frame's origin without one).
fn ee_centre(validator: &Validator, q: &Joints) -> Vector3<f64> {
    let frames = validator.robot().fk_frames(q);
    match validator.parts().first() {
        Some(part) => {
            (part_pose(&frames, part) * Point3::from(part.shape.bounding_ball().0)).coords
        }
        None => validator.robot().fk(q).translation.vector,
    }
}
