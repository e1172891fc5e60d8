//! Camera calibration: intrinsics and distortion, read from and written to OpenCV FileStorage
//! YAML/XML (`camera_matrix`, `distortion_coefficients`, `image_width`, `image_height`, as
//! OpenCV's own calibration tools write them).

use std::path::Path;

use nalgebra::Matrix3;
use opencv::core::{FileStorage, FileStorage_Mode, Mat};
use opencv::prelude::*;

use crate::TrackingError;

/// Intrinsics `K`, distortion `(k1, k2, p1, p2[, k3…])` and the image size they belong to.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Camera matrix.
    pub k: Matrix3<f64>,
    /// Distortion coefficients in OpenCV's order.
    pub dist: Vec<f64>,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

impl Calibration {
    /// A pinhole camera with focal length `f` (px), the principal point at the centre and no
    /// distortion.
    pub fn ideal(width: u32, height: u32, f: f64) -> Self {
        let k = Matrix3::new(
            f,
            0.0,
            f64::from(width) / 2.0,
            0.0,
            f,
            f64::from(height) / 2.0,
            0.0,
            0.0,
            1.0,
        );
        Self {
            k,
            dist: vec![0.0; 5],
            width,
            height,
        }
    }

    /// A camera from its intrinsics (px) and distortion `k1 k2 p1 p2 k3` (padded to five).
    pub fn from_intrinsics(
        width: u32,
        height: u32,
        [fx, fy, cx, cy]: [f64; 4],
        dist: &[f64],
    ) -> Self {
        let mut dist = dist.to_vec();
        dist.resize(5, 0.0);
        Self {
            k: Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0),
            dist,
            width,
            height,
        }
    }

    /// `K` as an OpenCV 3×3 `CV_64F` matrix.
    pub fn k_mat(&self) -> Result<Mat, TrackingError> {
        let rows: Vec<Vec<f64>> = (0..3)
            .map(|r| (0..3).map(|c| self.k[(r, c)]).collect())
            .collect();
        Ok(Mat::from_slice_2d(&rows)?)
    }

    /// The distortion coefficients as a 1×n `CV_64F` matrix.
    pub fn dist_mat(&self) -> Result<Mat, TrackingError> {
        Ok(Mat::from_slice(&self.dist)?.try_clone()?)
    }

    /// Checks that frames of `width × height` fit this calibration.
    pub fn check_size(&self, width: u32, height: u32) -> Result<(), TrackingError> {
        if (width, height) != (self.width, self.height) {
            return Err(TrackingError::Invalid(format!(
                "the calibration is for {}×{} images but the frames are {width}×{height}; recalibrate or set the camera to {}×{}",
                self.width, self.height, self.width, self.height
            )));
        }
        Ok(())
    }

    /// Reads an OpenCV FileStorage file (`.yaml`, `.yml`, `.xml` or `.json`).
    pub fn load(path: &Path) -> Result<Self, TrackingError> {
        let name = path.display().to_string();
        let err = |message: String| TrackingError::File {
            path: name.clone(),
            message,
        };
        if !path.is_file() {
            return Err(err("no such calibration file".into()));
        }
        let fs = FileStorage::new_def(&name, FileStorage_Mode::READ as i32)
            .map_err(|e| err(format!("not an OpenCV FileStorage file: {e}")))?;
        if !fs.is_opened()? {
            return Err(err("cannot open as OpenCV FileStorage".into()));
        }
        let mat = |key: &str| -> Result<Mat, TrackingError> {
            let node = fs.get(key)?;
            if node.empty()? {
                return Err(err(format!(
                    "missing '{key}' (expected camera_matrix, distortion_coefficients, image_width, image_height)"
                )));
            }
            Ok(node.mat()?)
        };
        let k = mat("camera_matrix")?;
        if k.rows() != 3 || k.cols() != 3 {
            return Err(err(format!(
                "camera_matrix: expected 3×3, found {}×{}",
                k.rows(),
                k.cols()
            )));
        }
        let mut km = Matrix3::zeros();
        for r in 0..3 {
            for c in 0..3 {
                km[(r, c)] = *k
                    .at_2d::<f64>(r as i32, c as i32)
                    .map_err(|e| err(format!("camera_matrix: expected doubles ({e})")))?;
            }
        }
        let d = mat("distortion_coefficients")?;
        let n = (d.rows() * d.cols()) as usize;
        if !matches!(n, 4 | 5 | 8 | 12 | 14) {
            return Err(err(format!(
                "distortion_coefficients: expected 4, 5, 8, 12 or 14 values, found {n}"
            )));
        }
        let mut dist = Vec::with_capacity(n);
        for i in 0..n as i32 {
            dist.push(
                *d.at::<f64>(i)
                    .map_err(|e| err(format!("distortion_coefficients: expected doubles ({e})")))?,
            );
        }
        let int = |key: &str| -> Result<u32, TrackingError> {
            let node = fs.get(key)?;
            if node.empty()? {
                return Err(err(format!("missing '{key}'")));
            }
            let v = node.to_i32()?;
            u32::try_from(v).ok().filter(|v| *v > 0).ok_or_else(|| {
                err(format!(
                    "{key}: expected a positive size in pixels, found {v}"
                ))
            })
        };
        let c = Self {
            k: km,
            dist,
            width: int("image_width")?,
            height: int("image_height")?,
        };
        if !(c.k[(0, 0)] > 0.0 && c.k[(1, 1)] > 0.0) || c.dist.iter().any(|v| !v.is_finite()) {
            return Err(err(
                "camera_matrix: expected positive focal lengths and finite values".into(),
            ));
        }
        Ok(c)
    }

    /// Writes an OpenCV FileStorage file atomically (the format follows the extension).
    pub fn save(&self, path: &Path, rms: Option<f64>) -> Result<(), TrackingError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("yaml");
        let tmp = path.with_extension(format!("tmp.{ext}"));
        let tname = tmp.display().to_string();
        {
            let mut fs = FileStorage::new_def(&tname, FileStorage_Mode::WRITE as i32)?;
            opencv::core::write_i32(&mut fs, "image_width", self.width as i32)?;
            opencv::core::write_i32(&mut fs, "image_height", self.height as i32)?;
            opencv::core::write_mat(&mut fs, "camera_matrix", &self.k_mat()?)?;
            opencv::core::write_mat(&mut fs, "distortion_coefficients", &self.dist_mat()?)?;
            if let Some(r) = rms {
                opencv::core::write_f64(&mut fs, "avg_reprojection_error", r)?;
            }
            fs.release()?;
        }
        std::fs::rename(&tmp, path).map_err(|e| TrackingError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// The result of a ChArUco calibration.
#[derive(Clone, Debug)]
pub struct CharucoCalibration {
    /// The calibration.
    pub calibration: Calibration,
    /// RMS reprojection error (px).
    pub rms: f64,
    /// Images used (those with at least 6 board corners).
    pub used: usize,
}

/// Calibrates from images of a ChArUco board of `squares_x × squares_y` squares of side `square`
/// with markers of side `marker` (m) from `dictionary`.
pub fn calibrate_charuco(
    images: &[Mat],
    squares_x: u32,
    squares_y: u32,
    square: f64,
    marker: f64,
    dictionary: &str,
) -> Result<CharucoCalibration, TrackingError> {
    use opencv::aruco;
    use opencv::core::{Point2f, Size, TermCriteria, Vector};
    let det = crate::Detector::for_board(dictionary)?;
    let board = aruco::CharucoBoard::create(
        squares_x as i32,
        squares_y as i32,
        square as f32,
        marker as f32,
        det.dictionary(),
    )?;
    let mut all_corners: Vector<Mat> = Vector::new();
    let mut all_ids: Vector<Mat> = Vector::new();
    let mut size = None;
    for img in images {
        let s = (img.cols(), img.rows());
        if *size.get_or_insert(s) != s {
            return Err(TrackingError::Invalid(
                "every calibration image must have the same size".into(),
            ));
        }
        let dets = det.detect(img)?;
        if dets.len() < 2 {
            continue;
        }
        let mut corners: Vector<Vector<Point2f>> = Vector::new();
        let mut ids: Vector<i32> = Vector::new();
        for d in &dets {
            corners.push(
                d.corners
                    .iter()
                    .map(|c| Point2f::new(c[0] as f32, c[1] as f32))
                    .collect(),
            );
            ids.push(d.id as i32);
        }
        let mut cc = Mat::default();
        let mut ci = Mat::default();
        let n =
            aruco::interpolate_corners_charuco_def(&corners, &ids, img, &board, &mut cc, &mut ci)?;
        if n >= 6 {
            all_corners.push(cc);
            all_ids.push(ci);
        }
    }
    let used = all_corners.len();
    let Some((w, h)) = size else {
        return Err(TrackingError::Invalid("no calibration images".into()));
    };
    if used < 4 {
        return Err(TrackingError::Invalid(format!(
            "only {used} images show the board well enough (6 corners or more); at least 4 are needed, from different angles"
        )));
    }
    let mut k = Mat::default();
    let mut dist = Mat::default();
    let mut rvecs: Vector<Mat> = Vector::new();
    let mut tvecs: Vector<Mat> = Vector::new();
    let criteria = TermCriteria::new(
        opencv::core::TermCriteria_COUNT + opencv::core::TermCriteria_EPS,
        100,
        1e-9,
    )?;
    let rms = aruco::calibrate_camera_charuco(
        &all_corners,
        &all_ids,
        &board,
        Size::new(w, h),
        &mut k,
        &mut dist,
        &mut rvecs,
        &mut tvecs,
        0,
        criteria,
    )?;
    let mut km = Matrix3::zeros();
    for r in 0..3 {
        for c in 0..3 {
            km[(r, c)] = *k.at_2d::<f64>(r as i32, c as i32)?;
        }
    }
    let n = (dist.rows() * dist.cols()) as usize;
    let mut dv = Vec::with_capacity(n);
    for i in 0..n as i32 {
        dv.push(*dist.at::<f64>(i)?);
    }
    Ok(CharucoCalibration {
        calibration: Calibration {
            k: km,
            dist: dv,
            width: w as u32,
            height: h as u32,
        },
        rms,
        used,
    })
}
