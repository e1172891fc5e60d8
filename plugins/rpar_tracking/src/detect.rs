//! ArUco detection with sub-pixel corner refinement, and each marker's pose from its four
//! corners: both IPPE solutions (`SOLVEPNP_IPPE_SQUARE`), the one consistent with the previous
//! frame kept, and its reprojection error.

use nalgebra::{Translation3, Vector3};
use opencv::aruco::{self, DetectorParameters, Dictionary, PREDEFINED_DICTIONARY_NAME};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Ptr, Vector, no_array};
use opencv::prelude::*;
use rpar_core::pose::Pose;
use rpar_core::tracking::{choose_ippe, rotation_from_rvec};
use serde::Serialize;

use crate::{Calibration, Response, TrackingError};

/// The dictionaries rpar accepts, by OpenCV name.
pub const DICTIONARIES: &[(&str, PREDEFINED_DICTIONARY_NAME)] = &[
    ("DICT_4X4_50", PREDEFINED_DICTIONARY_NAME::DICT_4X4_50),
    ("DICT_4X4_100", PREDEFINED_DICTIONARY_NAME::DICT_4X4_100),
    ("DICT_4X4_250", PREDEFINED_DICTIONARY_NAME::DICT_4X4_250),
    ("DICT_4X4_1000", PREDEFINED_DICTIONARY_NAME::DICT_4X4_1000),
    ("DICT_5X5_50", PREDEFINED_DICTIONARY_NAME::DICT_5X5_50),
    ("DICT_5X5_100", PREDEFINED_DICTIONARY_NAME::DICT_5X5_100),
    ("DICT_5X5_250", PREDEFINED_DICTIONARY_NAME::DICT_5X5_250),
    ("DICT_5X5_1000", PREDEFINED_DICTIONARY_NAME::DICT_5X5_1000),
    ("DICT_6X6_50", PREDEFINED_DICTIONARY_NAME::DICT_6X6_50),
    ("DICT_6X6_100", PREDEFINED_DICTIONARY_NAME::DICT_6X6_100),
    ("DICT_6X6_250", PREDEFINED_DICTIONARY_NAME::DICT_6X6_250),
    ("DICT_6X6_1000", PREDEFINED_DICTIONARY_NAME::DICT_6X6_1000),
    ("DICT_7X7_50", PREDEFINED_DICTIONARY_NAME::DICT_7X7_50),
    ("DICT_7X7_100", PREDEFINED_DICTIONARY_NAME::DICT_7X7_100),
    ("DICT_7X7_250", PREDEFINED_DICTIONARY_NAME::DICT_7X7_250),
    ("DICT_7X7_1000", PREDEFINED_DICTIONARY_NAME::DICT_7X7_1000),
    (
        "DICT_ARUCO_ORIGINAL",
        PREDEFINED_DICTIONARY_NAME::DICT_ARUCO_ORIGINAL,
    ),
];

/// A predefined dictionary by name.
pub fn dictionary(name: &str) -> Result<Ptr<Dictionary>, TrackingError> {
    let (_, d) = DICTIONARIES
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| {
            TrackingError::Invalid(format!(
                "unknown ArUco dictionary '{name}'; expected one of {}",
                DICTIONARIES
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?;
    Ok(aruco::get_predefined_dictionary(*d)?)
}

/// The number of markers in a predefined dictionary (its ids are `0..n`).
pub fn dictionary_size(name: &str) -> Result<u32, TrackingError> {
    let d = dictionary(name)?;
    Ok(d.bytes_list().rows().max(0) as u32)
}

/// One detected marker: id and corners (px) in OpenCV's order (top-left, top-right,
/// bottom-right, bottom-left of the marker image).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Detection {
    /// Dictionary id.
    pub id: u32,
    /// The four corners (px).
    pub corners: [[f64; 2]; 4],
}

/// A marker's pose from one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MarkerObservation {
    /// The detection.
    pub detection: Detection,
    /// `camera_T_marker`: marker centre at the origin, z out of the marker face.
    pub camera_t_marker: Pose,
    /// The same as OpenCV's Rodrigues vector.
    pub rvec: [f64; 3],
    /// The same translation (m).
    pub tvec: [f64; 3],
    /// RMS reprojection error of the corners (px).
    pub reproj_px: f64,
    /// Both IPPE solutions with their reprojection errors.
    pub solutions: Vec<(Pose, f64)>,
}

/// The side (px) ArUco3 scales the smallest expected marker to before searching contours: the
/// paper's τc, 16–32 in practice.
pub const ARUCO3_CANONICAL_PX: f64 = 32.0;

/// Detector with its dictionary and parameters.
pub struct Detector {
    dict: Ptr<Dictionary>,
    params: Ptr<DetectorParameters>,
    /// Refine each marker's corners in a window scaled with its size ([`refine_window`]).
    subpix: bool,
    /// How the images' grey levels encode light, for locating the ink's edges.
    response: Response,
}

/// The half-size (px) of the sub-pixel corner window for a marker whose shortest side is
/// `side_px` with `bits` cells across (the dictionary's bits plus the two border cells): half of
/// one cell, at least 2 px and at most 5 (OpenCV 4.6's fixed window, which on a small marker
/// reaches into its inner cells and drags the corner inside the black square; OpenCV 4.8+
/// scales it with the cell too, by 0.3). Half a cell keeps the window inside the black border
/// and, measured on the synthetic camera, keeps the 8 cm marker at 0.5 m at 1.2 mm (as before)
/// and at 1 m at 6.2 mm (5.2 mm with the fixed window, 7.6 mm with a third of a cell), while at
/// 1.5 m it is 17 mm where the fixed window gave 141 mm.
pub fn refine_window(side_px: f64, bits: u32) -> i32 {
    let cell = side_px / f64::from(bits.max(3));
    ((cell / 2.0).round() as i32).clamp(2, 5)
}

impl Detector {
    /// A detector for a dictionary, with sub-pixel corner refinement.
    pub fn new(dictionary_name: &str) -> Result<Self, TrackingError> {
        let dict = dictionary(dictionary_name)?;
        let mut params = DetectorParameters::create()?;
        // The contour corners; they are refined here, in a window that fits the marker.
        params.set_corner_refinement_method(aruco::CORNER_REFINE_NONE);
        Ok(Self {
            dict,
            params,
            subpix: true,
            response: Response::Srgb,
        })
    }

    /// A detector for the markers of a ChArUco board: no sub-pixel refinement of the marker
    /// corners. On a board, a marker's corner sits a few pixels from the chessboard corners
    /// around it, and sub-pixel refinement drags it towards them (measured: 4 px on synthetic
    /// views of a 4 cm / 3 cm board at 0.5 m); the board's own corners are refined by the
    /// ChArUco interpolation instead.
    pub fn for_board(dictionary_name: &str) -> Result<Self, TrackingError> {
        let dict = dictionary(dictionary_name)?;
        let mut params = DetectorParameters::create()?;
        params.set_corner_refinement_method(aruco::CORNER_REFINE_NONE);
        Ok(Self {
            dict,
            params,
            subpix: false,
            response: Response::Srgb,
        })
    }

    /// A detector using ArUco3 (Romero-Ramirez et al., "Speeded up detection of squared
    /// fiducial markers", 2018): contours are searched in a copy of the image scaled so that
    /// the smallest marker expected, `min_marker_px` pixels on a side, is
    /// [`ARUCO3_CANONICAL_PX`] pixels there, then decoded at full resolution. `max_side` is the
    /// image's larger side (px). Markers smaller than `min_marker_px` may be missed.
    pub fn aruco3(
        dictionary_name: &str,
        min_marker_px: f64,
        max_side: u32,
    ) -> Result<Self, TrackingError> {
        let mut d = Self::new(dictionary_name)?;
        let tau_c = ARUCO3_CANONICAL_PX.min(min_marker_px.floor().max(8.0));
        // OpenCV's eq. (2): the smallest side found is τc + max(w, h)·τi.
        let tau_i = ((min_marker_px - tau_c) / f64::from(max_side.max(1))).clamp(0.0, 1.0);
        d.params.set_use_aruco3_detection(true);
        d.params.set_min_side_length_canonical_img(tau_c as i32);
        d.params
            .set_min_marker_length_ratio_original_img(tau_i as f32);
        Ok(d)
    }

    /// The detector for images whose grey levels encode light by `response` (sRGB, as real
    /// cameras write them, unless told otherwise).
    #[must_use]
    pub fn with_response(mut self, response: Response) -> Self {
        self.response = response;
        self
    }

    /// Decodes images by `response` from now on.
    pub fn set_response(&mut self, response: Response) {
        self.response = response;
    }

    /// Cells across a marker: the dictionary's bits and the two border cells.
    pub fn bits(&self) -> u32 {
        u32::try_from(self.dict.marker_size()).unwrap_or(4) + 2
    }

    /// The dictionary.
    pub fn dictionary(&self) -> &Ptr<Dictionary> {
        &self.dict
    }

    /// Detects markers inside the rectangle `[x, y, width, height]` (px, clamped to the image),
    /// with corners in the whole image's pixels.
    pub fn detect_in(&self, image: &Mat, rect: [i32; 4]) -> Result<Vec<Detection>, TrackingError> {
        let size = image.size()?;
        let x0 = rect[0].clamp(0, size.width);
        let y0 = rect[1].clamp(0, size.height);
        let x1 = (rect[0] + rect[2]).clamp(0, size.width);
        let y1 = (rect[1] + rect[3]).clamp(0, size.height);
        if x1 - x0 < 8 || y1 - y0 < 8 {
            return Ok(Vec::new());
        }
        let crop = Mat::roi(image, opencv::core::Rect::new(x0, y0, x1 - x0, y1 - y0))?;
        let mut out = self.detect(&crop)?;
        for d in &mut out {
            for c in &mut d.corners {
                c[0] += f64::from(x0);
                c[1] += f64::from(y0);
            }
        }
        Ok(out)
    }

    /// Detects markers in a grey (or colour) image.
    pub fn detect(
        &self,
        image: &impl opencv::core::ToInputArray,
    ) -> Result<Vec<Detection>, TrackingError> {
        let mut corners: Vector<Vector<Point2f>> = Vector::new();
        let mut ids: Vector<i32> = Vector::new();
        let mut rejected: Vector<Vector<Point2f>> = Vector::new();
        aruco::detect_markers(
            image,
            &self.dict,
            &mut corners,
            &mut ids,
            &self.params,
            &mut rejected,
        )?;
        let mut out = Vec::with_capacity(ids.len());
        let grey = if self.subpix && !ids.is_empty() {
            Some(grey_of(image)?)
        } else {
            None
        };
        let bits = self.bits();
        for (i, id) in ids.iter().enumerate() {
            let mut c = corners.get(i)?;
            if c.len() != 4 || id < 0 {
                continue;
            }
            if let Some(g) = &grey {
                refine_corners(g, &mut c, bits)?;
                refine_by_edges(g, &mut c, bits, self.response)?;
            }
            let mut cs = [[0.0; 2]; 4];
            for (k, p) in c.iter().enumerate() {
                cs[k] = [f64::from(p.x), f64::from(p.y)];
            }
            out.push(Detection {
                id: id as u32,
                corners: cs,
            });
        }
        out.sort_by_key(|d| d.id);
        Ok(out)
    }
}

/// A contiguous copy of `m` when its rows are not contiguous (a window of a larger frame), for
/// code that reads its bytes at once: `contiguous(m)?.as_ref().unwrap_or(m)`.
pub(crate) fn contiguous(m: &Mat) -> opencv::Result<Option<Mat>> {
    if m.is_continuous() {
        Ok(None)
    } else {
        m.try_clone().map(Some)
    }
}

/// The image as 8-bit grey (a copy only when it has colour).
pub(crate) fn grey_of(image: &impl opencv::core::ToInputArray) -> Result<Mat, TrackingError> {
    let input = image.input_array()?;
    let m = input.get_mat(-1)?;
    if m.channels() == 1 {
        return Ok(m);
    }
    let mut g = Mat::default();
    let code = if m.channels() == 4 {
        opencv::imgproc::COLOR_BGRA2GRAY
    } else {
        opencv::imgproc::COLOR_BGR2GRAY
    };
    opencv::imgproc::cvt_color_def(&m, &mut g, code)?;
    Ok(g)
}

/// Sub-pixel refinement of one marker's four corners, in a window of [`refine_window`] for its
/// shortest side (30 iterations or 0.01 px, as OpenCV's aruco module iterates).
fn refine_corners(grey: &Mat, c: &mut Vector<Point2f>, bits: u32) -> Result<(), TrackingError> {
    let p: Vec<Point2f> = c.iter().collect();
    let side = (0..4)
        .map(|k| {
            let (a, b) = (p[k], p[(k + 1) % 4]);
            f64::from((a.x - b.x).hypot(a.y - b.y))
        })
        .fold(f64::INFINITY, f64::min);
    let w = refine_window(side, bits);
    let criteria = opencv::core::TermCriteria::new(
        opencv::core::TermCriteria_Type::COUNT as i32 + opencv::core::TermCriteria_Type::EPS as i32,
        30,
        0.01,
    )?;
    opencv::imgproc::corner_sub_pix(
        grey,
        c,
        opencv::core::Size::new(w, w),
        opencv::core::Size::new(-1, -1),
        criteria,
    )?;
    Ok(())
}

/// The grey image's pixels, row stride and size, for sampling.
pub(crate) struct Pixels<'a> {
    data: &'a [u8],
    step: usize,
    width: usize,
    height: usize,
}

impl<'a> Pixels<'a> {
    /// The pixels of a continuous 8-bit grey image.
    pub(crate) fn of(grey: &'a Mat) -> Result<Self, TrackingError> {
        let size = grey.size()?;
        Ok(Self {
            data: grey.data_bytes()?,
            step: size.width.max(0) as usize,
            width: size.width.max(0) as usize,
            height: size.height.max(0) as usize,
        })
    }

    /// Bilinear grey at `(x, y)` (OpenCV pixel centres), or `None` outside the image.
    pub(crate) fn at(&self, x: f64, y: f64) -> Option<f64> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        if x0 + 1 >= self.width || y0 + 1 >= self.height {
            return None;
        }
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let p = |c: usize, r: usize| f64::from(self.data[r * self.step + c]);
        Some(
            (p(x0, y0) * (1.0 - fx) + p(x0 + 1, y0) * fx) * (1.0 - fy)
                + (p(x0, y0 + 1) * (1.0 - fx) + p(x0 + 1, y0 + 1) * fx) * fy,
        )
    }
}

/// The least contrast (grey levels) between the ink and the paper for an edge to be used.
const EDGE_CONTRAST: f64 = 30.0;

/// Profiles across one side of a marker, at most (evenly along its middle 60 %).
const EDGE_SAMPLES: usize = 16;

/// The spacing of a profile's samples (px, bilinear).
const PROFILE_STEP: f64 = 0.5;

/// The most samples past the first in one profile.
const PROFILE_MAX: usize = 20;

/// Where one side of the marker's black border meets the white around it, as a line through a
/// point with a unit direction: at up to [`EDGE_SAMPLES`] places along the middle 60 % of the
/// side, the 50 %
/// crossing between the ink and paper levels of the profile across the side, and the line
/// fitted to the crossings. `None` when the side has too little contrast or too few crossings
/// (a hand over it, the image's edge).
fn edge_line(
    px: &Pixels<'_>,
    (a, b): ([f64; 2], [f64; 2]),
    cell: f64,
    response: Response,
) -> Option<([f64; 2], [f64; 2])> {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    if len < 8.0 {
        return None;
    }
    let u = [dx / len, dy / len];
    // Outward: the corners run clockwise on the image (y down), the ink on the right.
    let n = [u[1], -u[0]];
    let reach = (0.8 * cell).clamp(1.5, 5.0);
    let steps = ((2.0 * reach / PROFILE_STEP).round() as usize).min(PROFILE_MAX);
    let mut profile = [0.0f64; PROFILE_MAX + 1];
    let mut crossings: Vec<[f64; 2]> = Vec::with_capacity(EDGE_SAMPLES);
    // Evenly along the middle 60 % of the side, at most EDGE_SAMPLES profiles.
    let count = ((0.6 * len) as usize).clamp(4, EDGE_SAMPLES);
    'samples: for j in 0..count {
        let s = len * (0.2 + 0.6 * (j as f64 + 0.5) / count as f64);
        let base = [a[0] + u[0] * s, a[1] + u[1] * s];
        for (i, v) in profile.iter_mut().enumerate().take(steps + 1) {
            let o = -reach + i as f64 * PROFILE_STEP;
            match px.at(base[0] + n[0] * o, base[1] + n[1] * o) {
                Some(g) => *v = g,
                None => continue 'samples,
            }
        }
        let profile = &profile[..=steps];
        let half = steps / 2;
        let ink = profile[..half]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let paper = profile[half..]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        if paper - ink < EDGE_CONTRAST {
            continue;
        }
        // Halfway in light, not in grey: where a blurred edge's light crosses half.
        let level = response.grey(0.5 * (response.light(ink) + response.light(paper)));
        // The crossing nearest the detected side.
        let mut best: Option<f64> = None;
        for i in 0..steps {
            let (p, q) = (profile[i], profile[i + 1]);
            if (p - level) * (q - level) <= 0.0 && p != q {
                let o = -reach + (i as f64 + (level - p) / (q - p)) * PROFILE_STEP;
                if best.is_none_or(|b: f64| o.abs() < b.abs()) {
                    best = Some(o);
                }
            }
        }
        if let Some(o) = best {
            crossings.push([base[0] + n[0] * o, base[1] + n[1] * o]);
        }
    }
    if crossings.len() < 4 || (crossings.len() as f64) < 0.4 * count as f64 {
        return None;
    }
    let m = crossings.len() as f64;
    let c = crossings
        .iter()
        .fold([0.0, 0.0], |s, p| [s[0] + p[0] / m, s[1] + p[1] / m]);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in &crossings {
        let (x, y) = (p[0] - c[0], p[1] - c[1]);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some((c, [angle.cos(), angle.sin()]))
}

/// Where two lines meet.
fn meet(l1: ([f64; 2], [f64; 2]), l2: ([f64; 2], [f64; 2])) -> Option<[f64; 2]> {
    let ((p, d), (q, e)) = (l1, l2);
    let den = d[0] * e[1] - d[1] * e[0];
    if den.abs() < 1e-6 {
        return None;
    }
    let t = ((q[0] - p[0]) * e[1] - (q[1] - p[1]) * e[0]) / den;
    Some([p[0] + d[0] * t, p[1] + d[1] * t])
}

/// The corners where the ink is: each side of the black border located where the light crosses
/// halfway between ink and paper (the grey levels decoded by the camera's [`Response`]; unbiased
/// for a symmetric blur, which a corner
/// refinement is not: on the synthetic bench it left the corners 0.1–0.5 px inside the ink, the
/// markers smaller and their poses 0.5–1 % too far), and each corner where two sides meet. A
/// corner stays where it was when either of its sides cannot be located, or when it would move
/// by more than half a cell.
pub(crate) fn refine_by_edges(
    grey: &Mat,
    c: &mut Vector<Point2f>,
    bits: u32,
    response: Response,
) -> Result<(), TrackingError> {
    if grey.typ() != opencv::core::CV_8UC1 {
        return Ok(());
    }
    // A window of a larger frame is copied out whole (its rows are not contiguous).
    let owned = contiguous(grey)?;
    let grey = owned.as_ref().unwrap_or(grey);
    let px = Pixels::of(grey)?;
    let p: Vec<[f64; 2]> = c.iter().map(|q| [f64::from(q.x), f64::from(q.y)]).collect();
    let side = (0..4)
        .map(|k| (p[k][0] - p[(k + 1) % 4][0]).hypot(p[k][1] - p[(k + 1) % 4][1]))
        .fold(f64::INFINITY, f64::min);
    let cell = side / f64::from(bits.max(3));
    let lines: Vec<Option<_>> = (0..4)
        .map(|k| edge_line(&px, (p[k], p[(k + 1) % 4]), cell, response))
        .collect();
    for k in 0..4 {
        // Corner k is where side k−1 (into it) and side k (out of it) meet.
        let (Some(before), Some(after)) = (lines[(k + 3) % 4], lines[k]) else {
            continue;
        };
        if let Some(q) = meet(before, after)
            && (q[0] - p[k][0]).hypot(q[1] - p[k][1]) <= 0.5 * cell
        {
            c.set(k, Point2f::new(q[0] as f32, q[1] as f32))?;
        }
    }
    Ok(())
}

/// The pose of a detected square marker of side `size` (m): both IPPE solutions, the one
/// consistent with `previous` kept.
pub fn marker_pose(
    det: &Detection,
    size: f64,
    calib: &Calibration,
    previous: Option<&Pose>,
) -> Result<MarkerObservation, TrackingError> {
    let (k, d) = (calib.k_mat()?, calib.dist_mat()?);
    marker_pose_in(det, size, &k, &d, previous)
}

/// [`marker_pose`] with the camera matrix and distortion already as OpenCV matrices.
pub fn marker_pose_in(
    det: &Detection,
    size: f64,
    k: &Mat,
    d: &Mat,
    previous: Option<&Pose>,
) -> Result<MarkerObservation, TrackingError> {
    let h = (size / 2.0) as f32;
    let object: Vector<Point3f> = Vector::from_iter([
        Point3f::new(-h, h, 0.0),
        Point3f::new(h, h, 0.0),
        Point3f::new(h, -h, 0.0),
        Point3f::new(-h, -h, 0.0),
    ]);
    let image: Vector<Point2f> = det
        .corners
        .iter()
        .map(|c| Point2f::new(c[0] as f32, c[1] as f32))
        .collect();
    let mut rvecs: Vector<Mat> = Vector::new();
    let mut tvecs: Vector<Mat> = Vector::new();
    let mut errs = Mat::default();
    let n = calib3d::solve_pnp_generic(
        &object,
        &image,
        k,
        d,
        &mut rvecs,
        &mut tvecs,
        false,
        calib3d::SolvePnPMethod::SOLVEPNP_IPPE_SQUARE,
        &no_array(),
        &no_array(),
        &mut errs,
    )?;
    let mut solutions = Vec::with_capacity(n as usize);
    for i in 0..n as usize {
        let (r, t) = (rvecs.get(i)?, tvecs.get(i)?);
        let rv = [*r.at::<f64>(0)?, *r.at::<f64>(1)?, *r.at::<f64>(2)?];
        let tv = [*t.at::<f64>(0)?, *t.at::<f64>(1)?, *t.at::<f64>(2)?];
        let e = if errs.rows() * errs.cols() <= i as i32 {
            f64::NAN
        } else if errs.depth() == opencv::core::CV_32F {
            f64::from(*errs.at::<f32>(i as i32)?)
        } else {
            *errs.at::<f64>(i as i32)?
        };
        let pose = Pose::from_parts(
            Translation3::from(Vector3::from(tv)),
            rotation_from_rvec(rv),
        );
        solutions.push((pose, e));
    }
    if solutions.is_empty() {
        return Err(TrackingError::Invalid(format!(
            "no pose for marker {}",
            det.id
        )));
    }
    let best = choose_ippe(&solutions, previous);
    let (pose, reproj_px) = solutions[best];
    Ok(MarkerObservation {
        detection: det.clone(),
        camera_t_marker: pose,
        rvec: rpar_core::tracking::rvec_from_rotation(&pose.rotation),
        tvec: pose.translation.vector.into(),
        reproj_px,
        solutions,
    })
}
