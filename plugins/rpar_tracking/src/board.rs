//! A board's pose from the markers of it that are seen: one `solvePnP` over every corner seen.
//!
//! Start: each seen marker's two IPPE solutions (the largest few markers), carried to the board
//! frame, and the board's previous pose; each is scored by the reprojection of every seen
//! corner, so a flip in one marker does not flip the board when others are seen. With one
//! marker seen, the solution nearer the previous pose is kept, as for a single marker. Then
//! Levenberg–Marquardt from that start over all corners. The marker that
//! then reprojects worst is dropped when, with the board fitted to the others, it reprojects
//! far worse than they do (a marker that a hand half covers, decoded with two corners on the
//! hand's edge); repeated for up to three markers.

use nalgebra::{Translation3, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Vector};
use opencv::prelude::*;
use rpar_core::pose::Pose;
use rpar_core::tracking::{BoardGeometry, choose_ippe, rotation_from_rvec, rvec_from_rotation};
use serde::Serialize;

use crate::detect::{Detection, marker_pose_in};
use crate::{Calibration, TrackingError};

/// How many of the seen markers (the largest in the image) give starting poses.
const STARTS: usize = 2;

/// A board's pose in one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoardObservation {
    /// The board's id.
    pub id: u32,
    /// `camera_T_board`, the board frame F in the camera.
    pub camera_t_board: Pose,
    /// The same as OpenCV's Rodrigues vector.
    pub rvec: [f64; 3],
    /// The same translation (m).
    pub tvec: [f64; 3],
    /// The ids of the board's markers used, ascending.
    pub used: Vec<u32>,
    /// How many markers the board has.
    pub total: usize,
    /// RMS reprojection error (px) per image coordinate over the corners used, as OpenCV's
    /// `solvePnP` reports a marker's: `sqrt(Σ|d|² / 2N)`.
    pub reproj_px: f64,
    /// The board's outline projected into the image (px), OpenCV's corner order.
    pub outline_px: [[f64; 2]; 4],
}

fn p3(v: &[f64; 3]) -> Point3f {
    Point3f::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

fn rvec_tvec(p: &Pose) -> Result<(Mat, Mat), TrackingError> {
    let r = rvec_from_rotation(&p.rotation);
    let t = p.translation.vector;
    Ok((
        Mat::from_slice(&r)?.try_clone()?,
        Mat::from_slice(&[t.x, t.y, t.z])?.try_clone()?,
    ))
}

fn pose_of(r: &Mat, t: &Mat) -> Result<Pose, TrackingError> {
    let rv = [*r.at::<f64>(0)?, *r.at::<f64>(1)?, *r.at::<f64>(2)?];
    let tv = [*t.at::<f64>(0)?, *t.at::<f64>(1)?, *t.at::<f64>(2)?];
    Ok(Pose::from_parts(
        Translation3::from(Vector3::from(tv)),
        rotation_from_rvec(rv),
    ))
}

/// The points of `object` projected through `pose`.
fn project(
    object: &Vector<Point3f>,
    pose: &Pose,
    k: &Mat,
    d: &Mat,
) -> Result<Vector<Point2f>, TrackingError> {
    let (r, t) = rvec_tvec(pose)?;
    let mut out: Vector<Point2f> = Vector::new();
    calib3d::project_points_def(object, &r, &t, k, d, &mut out)?;
    Ok(out)
}

/// `object` projected through `pose` on [`Camera`]'s model: the starting poses are scored
/// without a call into OpenCV each. `None` for a calibration with more than five distortion
/// coefficients, or a point behind the camera.
fn project_native(
    object: &Vector<Point3f>,
    pose: &Pose,
    calib: &Calibration,
) -> Option<Vec<[f64; 2]>> {
    let cam = Camera::new(calib)?;
    object
        .iter()
        .map(|p| {
            let x = pose * nalgebra::Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
            cam.project(&x.coords)
        })
        .collect()
}

/// RMS distance (px) between `image` and `object` projected through `pose` (infinite for a
/// pose that puts a point behind the camera).
fn score(
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    pose: &Pose,
    calib: &Calibration,
    k: &Mat,
    d: &Mat,
) -> Result<f64, TrackingError> {
    let Some(proj) = project_native(object, pose, calib) else {
        return reprojection(object, image, pose, k, d);
    };
    let n = image.len().max(1) as f64;
    if proj.len() != image.len() {
        return Ok(f64::INFINITY);
    }
    let sum: f64 = proj
        .iter()
        .zip(image.iter())
        .map(|(a, b)| (a[0] - f64::from(b.x)).powi(2) + (a[1] - f64::from(b.y)).powi(2))
        .sum();
    Ok((sum / n).sqrt())
}

/// RMS distance (px) between `image` and `object` projected through `pose`.
fn reprojection(
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    pose: &Pose,
    k: &Mat,
    d: &Mat,
) -> Result<f64, TrackingError> {
    let proj = project(object, pose, k, d)?;
    let n = image.len().max(1) as f64;
    let sum: f64 = proj
        .iter()
        .zip(image.iter())
        .map(|(a, b)| f64::from((a.x - b.x).powi(2) + (a.y - b.y).powi(2)))
        .sum();
    Ok((sum / n).sqrt())
}

/// The area (px²) of a detection's quadrilateral.
fn area(d: &Detection) -> f64 {
    let c = &d.corners;
    0.5 * (0..4)
        .map(|k| {
            let (a, b) = (c[k], c[(k + 1) % 4]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
}

/// The pose of board `g` from the frame's detections (those of other markers are ignored), or
/// `None` when none of its markers is seen. `previous` is the board's pose in the previous
/// frame, to keep a one-marker view from flipping.
pub fn board_pose(
    g: &BoardGeometry,
    detections: &[Detection],
    calib: &Calibration,
    previous: Option<&Pose>,
) -> Result<Option<BoardObservation>, TrackingError> {
    let mut seen: Vec<(usize, &Detection)> = detections
        .iter()
        .filter_map(|d| g.index_of(d.id).map(|i| (i, d)))
        .collect();
    if seen.is_empty() {
        return Ok(None);
    }
    seen.sort_by_key(|(i, _)| *i);
    let (k, dist) = (calib.k_mat()?, calib.dist_mat()?);
    let mut pose = None;
    let mut reproj_px = 0.0;
    for _ in 0..MAX_DROPS + 1 {
        let (object, image) = points(g, &seen);
        let start = match pose {
            Some(p) => p,
            None => starting_pose(g, &seen, calib, previous, &object, &image, &k, &dist)?,
        };
        let refined = refine(&object, &image, &start, calib, &k, &dist)?;
        reproj_px = reprojection(&object, &image, &refined, &k, &dist)?;
        pose = Some(refined);
        if seen.len() < 3 {
            break;
        }
        let (worst, worst_px) = worst_marker(&object, &image, &refined, &k, &dist)?;
        if worst_px < OUTLIER_GATE_PX {
            break;
        }
        // Fitted without it, does it stand out from the others?
        let mut rest = seen.clone();
        let (_, bad) = rest.remove(worst);
        let (ro, ri) = points(g, &rest);
        let without = refine(&ro, &ri, &refined, calib, &k, &dist)?;
        let rest_px = reprojection(&ro, &ri, &without, &k, &dist)?;
        let (bo, bi) = points(g, &[(g.index_of(bad.id).unwrap_or(0), bad)]);
        let bad_px = reprojection(&bo, &bi, &without, &k, &dist)?;
        if bad_px > OUTLIER_RATIO * rest_px && bad_px > OUTLIER_PX {
            seen = rest;
            pose = Some(without);
            reproj_px = rest_px;
        } else {
            break;
        }
    }
    let Some(pose) = pose else {
        return Ok(None);
    };
    let outline: Vector<Point3f> = g.outline().iter().map(p3).collect();
    let o = project(&outline, &pose, &k, &dist)?;
    let mut outline_px = [[0.0; 2]; 4];
    for (k, p) in o.iter().enumerate().take(4) {
        outline_px[k] = [f64::from(p.x), f64::from(p.y)];
    }
    let mut used: Vec<u32> = seen.iter().map(|(_, d)| d.id).collect();
    used.sort_unstable();
    Ok(Some(BoardObservation {
        id: g.id,
        camera_t_board: pose,
        rvec: rvec_from_rotation(&pose.rotation),
        tvec: pose.translation.vector.into(),
        used,
        total: g.markers.len(),
        reproj_px: reproj_px / std::f64::consts::SQRT_2,
        outline_px,
    }))
}

/// The corners of the seen markers: in F and in the image.
fn points(g: &BoardGeometry, seen: &[(usize, &Detection)]) -> (Vector<Point3f>, Vector<Point2f>) {
    let mut object: Vector<Point3f> = Vector::new();
    let mut image: Vector<Point2f> = Vector::new();
    for (i, d) in seen {
        for (c3, c2) in g.markers[*i].corners.iter().zip(d.corners.iter()) {
            object.push(p3(c3));
            image.push(Point2f::new(c2[0] as f32, c2[1] as f32));
        }
    }
    (object, image)
}

/// Levenberg–Marquardt over every corner from `start`: in Rust on [`project_native`]'s camera
/// model (a tenth of OpenCV's `SOLVEPNP_ITERATIVE` time on a 24-marker board, to the same
/// minimum), or OpenCV's for a calibration with more than five distortion coefficients.
fn refine(
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    start: &Pose,
    calib: &Calibration,
    k: &Mat,
    dist: &Mat,
) -> Result<Pose, TrackingError> {
    if let Some(p) = refine_native(object, image, start, calib) {
        return Ok(p);
    }
    let (mut r, mut t) = rvec_tvec(start)?;
    calib3d::solve_pnp(
        object,
        image,
        k,
        dist,
        &mut r,
        &mut t,
        true,
        calib3d::SolvePnPMethod::SOLVEPNP_ITERATIVE as i32,
    )?;
    pose_of(&r, &t)
}

/// OpenCV's camera model with up to five distortion coefficients (k1, k2, p1, p2, k3), in
/// Rust, for the starting poses' scores and the refinement.
struct Camera {
    f: [f64; 5],
    dist: [f64; 5],
}

impl Camera {
    fn new(calib: &Calibration) -> Option<Self> {
        if calib.dist.len() > 5 {
            return None;
        }
        let c = |i: usize| calib.dist.get(i).copied().unwrap_or(0.0);
        let k = &calib.k;
        Some(Self {
            f: [k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 1)], k[(1, 2)]],
            dist: [c(0), c(1), c(2), c(3), c(4)],
        })
    }

    /// The residuals (px) of `object` through (`r`, `t`) against `image`, into `out`; `false`
    /// when a point is behind the camera.
    fn residuals(
        &self,
        object: &[Vector3<f64>],
        image: &[[f64; 2]],
        r: &nalgebra::Matrix3<f64>,
        t: &Vector3<f64>,
        out: &mut [f64],
    ) -> bool {
        for (i, (p, m)) in object.iter().zip(image).enumerate() {
            let Some(q) = self.project(&(r * p + t)) else {
                return false;
            };
            out[2 * i] = q[0] - m[0];
            out[2 * i + 1] = q[1] - m[1];
        }
        true
    }

    /// The pixel of a point in the camera frame, or `None` behind the camera.
    fn project(&self, x: &Vector3<f64>) -> Option<[f64; 2]> {
        if x.z <= 0.0 {
            return None;
        }
        let [k1, k2, p1, p2, k3] = self.dist;
        let [fx, s, cx, fy, cy] = self.f;
        let (a, b) = (x.x / x.z, x.y / x.z);
        let r2 = a * a + b * b;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = a * radial + 2.0 * p1 * a * b + p2 * (r2 + 2.0 * a * a);
        let yd = b * radial + p1 * (r2 + 2.0 * b * b) + 2.0 * p2 * a * b;
        Some([fx * xd + s * yd + cx, fy * yd + cy])
    }
}

/// Levenberg–Marquardt on the native camera model, forward-difference Jacobian.
fn refine_native(
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    start: &Pose,
    calib: &Calibration,
) -> Option<Pose> {
    use nalgebra::{Matrix6, Vector6};
    let cam = Camera::new(calib)?;
    let obj: Vec<Vector3<f64>> = object
        .iter()
        .map(|p| Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)))
        .collect();
    let img: Vec<[f64; 2]> = image
        .iter()
        .map(|p| [f64::from(p.x), f64::from(p.y)])
        .collect();
    let n = 2 * obj.len();
    let eval = |p: &Pose, out: &mut [f64]| {
        let r = p.rotation.to_rotation_matrix().into_inner();
        cam.residuals(&obj, &img, &r, &p.translation.vector, out)
    };
    let (mut r, mut rc, mut col) = (vec![0.0; n], vec![0.0; n], vec![0.0; 6 * n]);
    let mut pose = *start;
    if !eval(&pose, &mut r) {
        return None;
    }
    let sq = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
    let mut cost = sq(&r);
    let mut lambda = 1e-3;
    let h = 1e-7;
    for _ in 0..50 {
        for c in 0..6 {
            let mut d = [0.0; 6];
            d[c] = h;
            if !eval(&rpar_core::pose::perturbed(&pose, &d), &mut rc) {
                return None;
            }
            for i in 0..n {
                col[c * n + i] = (rc[i] - r[i]) / h;
            }
        }
        let mut jtj = Matrix6::<f64>::zeros();
        let mut jtr = Vector6::<f64>::zeros();
        for a in 0..6 {
            let ca = &col[a * n..(a + 1) * n];
            jtr[a] = ca.iter().zip(&r).map(|(x, y)| x * y).sum();
            for b in a..6 {
                let v: f64 = ca
                    .iter()
                    .zip(&col[b * n..(b + 1) * n])
                    .map(|(x, y)| x * y)
                    .sum();
                jtj[(a, b)] = v;
                jtj[(b, a)] = v;
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj;
            for i in 0..6 {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = rpar_core::pose::perturbed(&pose, step.as_ref());
            if eval(&candidate, &mut rc) && sq(&rc) < cost {
                let new_cost = sq(&rc);
                let done = cost - new_cost < 1e-12 * cost.max(1e-30) || step.norm() < 1e-12;
                pose = candidate;
                std::mem::swap(&mut r, &mut rc);
                cost = new_cost;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                if done {
                    return Some(pose);
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Some(pose)
}

/// At most this many markers are dropped as outliers from one board pose.
const MAX_DROPS: usize = 3;

/// A marker is an outlier when, with the board fitted to the others, its corners reproject this
/// many times worse than theirs, and by more than [`OUTLIER_PX`]. A marker that a hand half
/// covers can still be decoded, with two corners on the hand's edge.
const OUTLIER_RATIO: f64 = 3.0;

/// See [`OUTLIER_RATIO`] (px).
const OUTLIER_PX: f64 = 0.5;

/// No marker is tried as an outlier while the worst one reprojects within this (px RMS): each
/// try costs a refinement.
const OUTLIER_GATE_PX: f64 = 0.3;

/// The index into the seen list of the marker whose corners reproject worst, and its RMS (px).
fn worst_marker(
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    pose: &Pose,
    k: &Mat,
    dist: &Mat,
) -> Result<(usize, f64), TrackingError> {
    let proj = project(object, pose, k, dist)?;
    let per = proj
        .as_slice()
        .chunks_exact(4)
        .zip(image.as_slice().chunks_exact(4))
        .map(|(a, b)| {
            a.iter()
                .zip(b)
                .map(|(p, q)| f64::from((p.x - q.x).powi(2) + (p.y - q.y).powi(2)))
                .sum::<f64>()
        });
    Ok(per
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or((0, 0.0), |(i, e)| (i, (e / 4.0).sqrt())))
}

/// The start for the refinement (see the module's notes).
#[allow(clippy::too_many_arguments)]
fn starting_pose(
    g: &BoardGeometry,
    seen: &[(usize, &Detection)],
    calib: &Calibration,
    previous: Option<&Pose>,
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    k: &Mat,
    dist: &Mat,
) -> Result<Pose, TrackingError> {
    let mut by_size: Vec<&(usize, &Detection)> = seen.iter().collect();
    by_size.sort_by(|a, b| area(b.1).total_cmp(&area(a.1)));
    let mut starts: Vec<(Pose, f64)> = Vec::new();
    for (i, d) in by_size.into_iter().take(STARTS) {
        let (side, board_t_marker) = g.marker_frames[*i];
        let obs = marker_pose_in(d, side, k, dist, None)?;
        for (camera_t_marker, e) in &obs.solutions {
            starts.push((camera_t_marker * board_t_marker.inverse(), *e));
        }
    }
    if seen.len() == 1 {
        // One marker: its two solutions, the one consistent with the previous frame.
        let best = choose_ippe(&starts, previous);
        return Ok(starts[best.min(starts.len() - 1)].0);
    }
    if let Some(p) = previous {
        starts.push((*p, 0.0));
    }
    let mut best: Option<(Pose, f64)> = None;
    for (p, _) in starts {
        let e = score(object, image, &p, calib, k, dist)?;
        if best.as_ref().is_none_or(|(_, b)| e < *b) {
            best = Some((p, e));
        }
    }
    best.map(|(p, _)| p)
        .ok_or_else(|| TrackingError::Invalid(format!("no starting pose for board {}", g.id)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rpar_core::pose;

    /// The Rust camera model that scores starting poses projects as OpenCV's `projectPoints`
    /// does, distortion included, within 1e-4 px.
    #[test]
    fn the_native_projection_is_opencvs() {
        let calib = Calibration::from_intrinsics(
            640,
            480,
            [590.7, 592.8, 322.3, 247.4],
            &[0.154, -0.249, 0.0035, -0.0011, 0.02],
        );
        let (k, d) = (calib.k_mat().expect("k"), calib.dist_mat().expect("d"));
        let object: Vector<Point3f> = (0..40)
            .map(|i| {
                let f = f64::from(i);
                Point3f::new(
                    (0.01 * f).sin() as f32 * 0.1,
                    (0.37 * f).cos() as f32 * 0.08,
                    0.0,
                )
            })
            .collect();
        for p in [
            pose::from_xyz_rpy([0.05, -0.03, 0.4], [2.9, 0.3, 0.5]),
            pose::from_xyz_rpy([-0.12, 0.09, 0.3], [3.1, -0.5, -1.2]),
        ] {
            let ours = project_native(&object, &p, &calib).expect("in front");
            let theirs = project(&object, &p, &k, &d).expect("opencv");
            for (a, b) in ours.iter().zip(theirs.iter()) {
                let e = (a[0] - f64::from(b.x)).hypot(a[1] - f64::from(b.y));
                assert!(e < 1e-4, "{a:?} against {b:?}");
            }
        }
    }
}
