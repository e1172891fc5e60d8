//! The camera's response measured from the markers themselves. An ArUco marker's black border is
//! exactly one cell wide. Each edge is located where the light crosses halfway between ink and
//! paper, and that needs the grey levels decoded by the right [`Response`]. With the wrong one,
//! every edge moves towards the ink or the paper by the same amount: the marker's outer square
//! and its border's inner edge move in opposite directions, so the border no longer measures
//! one cell of the square that its own outer edges give. That holds for any blur symmetric
//! about the edge (a lens, the pixels' area); the profile's shape alone does not tell the two
//! responses apart when the blur is under a pixel.
//!
//! A print whose ink spreads (dot gain) reads the same way, and is corrected with it: the
//! response chosen is the one that puts the edges where the printed geometry says they are.
//! On the real photographs in the suite, the ArUco library's board and OpenCV's marker photo
//! fit linear, the MoveIt grid fits sRGB, and the MoveIt ChArUco photo fits neither (no verdict).
//!
//! For each candidate response, [`ResponseTally`] refines a marker's corners by that response,
//! maps the marker's cells into the image, and measures where the border's inner edge is, next
//! to each white cell of the first ring, in cells from where it should be. The response whose
//! borders measure one cell wins, when the difference is clear of the scatter.

use std::fmt;

use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;

use crate::detect::{Pixels, refine_by_edges};
use crate::{Response, TrackingError};

/// The responses told apart, in the order of [`ResponseFound::offsets`].
pub const CANDIDATES: [Response; 2] = [Response::Linear, Response::Srgb];

/// The fewest inner-edge profiles before a verdict.
const MIN_PROFILES: usize = 24;

/// A verdict needs the losing response's mean offset this many standard errors further from zero
/// than the winner's.
const CLEAR: f64 = 4.0;

/// The winner's mean offset must be within this (cells) for the verdict: a border that neither
/// response puts at one cell (a camera with another tone curve) gives none.
const FIT: f64 = 0.05;

/// The smallest cell (px) measured: below it the blur reaches across the border.
const MIN_CELL_PX: f64 = 4.0;

/// Profile samples across the inner edge (from the border's middle to the white cell's).
const STEPS: usize = 40;

/// The least contrast (grey levels) between a border and the white cell beside it.
const CONTRAST: f64 = 30.0;

/// Running sums of one candidate's offsets (cells).
#[derive(Clone, Copy, Debug, Default)]
struct Sums {
    n: usize,
    sum: f64,
    sum_sq: f64,
}

impl Sums {
    fn add(&mut self, v: f64) {
        self.n += 1;
        self.sum += v;
        self.sum_sq += v * v;
    }

    fn mean(&self) -> f64 {
        self.sum / self.n.max(1) as f64
    }

    /// The standard error of the mean.
    fn se(&self) -> f64 {
        let n = self.n.max(2) as f64;
        let var = (self.sum_sq / n - self.mean().powi(2)).max(0.0) * n / (n - 1.0);
        (var / n).sqrt()
    }
}

/// Inner-edge offsets gathered from markers, for each of [`CANDIDATES`].
#[derive(Clone, Debug, Default)]
pub struct ResponseTally {
    sums: [Sums; 2],
    markers: usize,
}

/// What the markers' edges say about the camera's response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResponseFound {
    /// The response whose borders measure one cell.
    pub response: Response,
    /// Markers measured.
    pub markers: usize,
    /// Inner-edge profiles measured.
    pub profiles: usize,
    /// The mean offset of the border's inner edge (cells, positive into the white) under each of
    /// [`CANDIDATES`].
    pub offsets: [f64; 2],
}

impl fmt::Display for ResponseFound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the camera's response is {} (from {} profiles on {} markers, the border's inner \
             edge off by {:+.3} cells as linear and {:+.3} as sRGB)",
            name(self.response),
            self.profiles,
            self.markers,
            self.offsets[0],
            self.offsets[1]
        )
    }
}

/// The response's name as calibration files write it.
pub fn name(r: Response) -> &'static str {
    match r {
        Response::Linear => "linear",
        Response::Srgb => "srgb",
    }
}

impl ResponseTally {
    /// Measures one detected marker of `bits` cells across (the dictionary's bits plus the two
    /// border cells) in an 8-bit grey image. Markers too small, or whose corners cannot be
    /// refined, add nothing.
    pub fn add(
        &mut self,
        grey: &Mat,
        corners: &[[f64; 2]; 4],
        bits: u32,
    ) -> Result<(), TrackingError> {
        if grey.typ() != opencv::core::CV_8UC1 || bits < 3 {
            return Ok(());
        }
        let owned = crate::detect::contiguous(grey)?;
        let grey = owned.as_ref().unwrap_or(grey);
        let side = (0..4)
            .map(|k| {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                (a[0] - b[0]).hypot(a[1] - b[1])
            })
            .fold(f64::INFINITY, f64::min);
        if side / f64::from(bits) < MIN_CELL_PX {
            return Ok(());
        }
        let px = Pixels::of(grey)?;
        let mut any = false;
        for (i, response) in CANDIDATES.into_iter().enumerate() {
            let mut c: Vector<Point2f> = corners
                .iter()
                .map(|p| Point2f::new(p[0] as f32, p[1] as f32))
                .collect();
            refine_by_edges(grey, &mut c, bits, response)?;
            let c: Vec<[f64; 2]> = c.iter().map(|p| [f64::from(p.x), f64::from(p.y)]).collect();
            let Some(h) = Homography::square(&c, f64::from(bits)) else {
                continue;
            };
            for offset in inner_edges(&px, &h, bits, response) {
                self.sums[i].add(offset);
                any = true;
            }
        }
        self.markers += usize::from(any);
        Ok(())
    }

    /// Profiles measured so far (under each candidate).
    pub fn profiles(&self) -> usize {
        self.sums[0].n.min(self.sums[1].n)
    }

    /// The response, once the borders tell clearly; `None` while they do not.
    pub fn verdict(&self) -> Option<ResponseFound> {
        if self.profiles() < MIN_PROFILES {
            return None;
        }
        let [l, s] = self.sums;
        let (best, other) = if l.mean().abs() <= s.mean().abs() {
            (0, 1)
        } else {
            (1, 0)
        };
        let (b, o) = (self.sums[best], self.sums[other]);
        let spread = b.se().hypot(o.se());
        let clear = o.mean().abs() - b.mean().abs() > CLEAR * spread;
        (clear && b.mean().abs() <= FIT).then_some(ResponseFound {
            response: CANDIDATES[best],
            markers: self.markers,
            profiles: self.profiles(),
            offsets: [l.mean(), s.mean()],
        })
    }
}

/// The map from a marker's cell coordinates (`0..bits` each way, x along its top side, y down
/// its left) to the image.
struct Homography([[f64; 3]; 3]);

impl Homography {
    /// From the four corners (top-left, top-right, bottom-right, bottom-left) of a square of
    /// side `s`.
    fn square(c: &[[f64; 2]], s: f64) -> Option<Self> {
        let src = [[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]];
        let mut a = nalgebra::SMatrix::<f64, 8, 8>::zeros();
        let mut b = nalgebra::SVector::<f64, 8>::zeros();
        for k in 0..4 {
            let ([x, y], [u, v]) = (src[k], c.get(k).copied()?);
            a.set_row(
                2 * k,
                &nalgebra::SMatrix::<f64, 1, 8>::from_row_slice(&[
                    x,
                    y,
                    1.0,
                    0.0,
                    0.0,
                    0.0,
                    -u * x,
                    -u * y,
                ]),
            );
            a.set_row(
                2 * k + 1,
                &nalgebra::SMatrix::<f64, 1, 8>::from_row_slice(&[
                    0.0,
                    0.0,
                    0.0,
                    x,
                    y,
                    1.0,
                    -v * x,
                    -v * y,
                ]),
            );
            b[2 * k] = u;
            b[2 * k + 1] = v;
        }
        let h = a.lu().solve(&b)?;
        Some(Self([
            [h[0], h[1], h[2]],
            [h[3], h[4], h[5]],
            [h[6], h[7], 1.0],
        ]))
    }

    fn map(&self, [x, y]: [f64; 2]) -> [f64; 2] {
        let m = &self.0;
        let w = m[2][0] * x + m[2][1] * y + m[2][2];
        [
            (m[0][0] * x + m[0][1] * y + m[0][2]) / w,
            (m[1][0] * x + m[1][1] * y + m[1][2]) / w,
        ]
    }
}

/// For each white cell of the first ring inside the border, where the border's inner edge is
/// (cells, positive into the white cell), along the profile from the border's middle to the
/// cell's middle, through the cell's middle line.
fn inner_edges(px: &Pixels<'_>, h: &Homography, bits: u32, response: Response) -> Vec<f64> {
    let b = f64::from(bits);
    let mut out = Vec::new();
    // Each side: a point at depth d into the marker and position j along the side.
    let sides: [&dyn Fn(f64, f64) -> [f64; 2]; 4] = [
        &|j, d| [j, d],
        &|j, d| [b - d, j],
        &|j, d| [b - j, b - d],
        &|j, d| [d, b - j],
    ];
    for at in sides {
        for cell in 1..bits - 1 {
            let j = f64::from(cell) + 0.5;
            let mut profile = [0.0; STEPS + 1];
            let mut inside = true;
            for (i, v) in profile.iter_mut().enumerate() {
                let d = 0.5 + i as f64 / STEPS as f64;
                let p = h.map(at(j, d));
                match px.at(p[0], p[1]) {
                    Some(g) => *v = g,
                    None => inside = false,
                }
            }
            if !inside {
                continue;
            }
            // The ink at the border's middle, the paper at the cell's: a white cell only.
            let ink = profile[..4].iter().sum::<f64>() / 4.0;
            let paper = profile[STEPS - 3..].iter().sum::<f64>() / 4.0;
            if paper - ink < CONTRAST {
                continue;
            }
            let level = response.grey(0.5 * (response.light(ink) + response.light(paper)));
            let crossings: Vec<f64> = (0..STEPS)
                .filter(|&i| profile[i] < level && profile[i + 1] >= level)
                .map(|i| {
                    let f = (level - profile[i]) / (profile[i + 1] - profile[i]);
                    0.5 + (i as f64 + f) / STEPS as f64
                })
                .collect();
            // One clean rise only: a second one is noise or a black neighbour's blur.
            if let [d] = crossings[..] {
                out.push(d - 1.0);
            }
        }
    }
    out
}
