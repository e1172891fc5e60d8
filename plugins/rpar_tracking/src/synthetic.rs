//! The synthetic camera: real ArUco bitmaps from the dictionary, each with a white quiet zone,
//! rendered through the calibrated intrinsics and distortion at poses from a scripted
//! trajectory, with optional sensor noise, blur and background. It knows every marker's true
//! pose in every frame, for tests and accuracy reports.
//!
//! Rendering casts four rays per pixel: each pixel's position is undistorted once (OpenCV's own
//! `undistortPoints`, iterated to convergence, so the distortion model is exactly OpenCV's), and each ray is intersected
//! with every marker plane; the nearest hit's cell of the marker bitmap gives the grey level.

use nalgebra::{Matrix3, Vector3};
use opencv::aruco;
use opencv::calib3d;
use opencv::core::{self, Mat, Point2d, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rpar_core::pose::Pose;
use rpar_core::rng::SplitMix64;

use crate::source::{Frame, FrameSource};
use crate::{Calibration, TrackingError};

pub use rpar_scene::synthetic::{
    Keyframe, SyntheticBoard, SyntheticError, SyntheticMarker, SyntheticScene, pose_at,
};

/// The calibration of a synthetic scene's simulated camera.
pub fn calibration(scene: &SyntheticScene) -> Calibration {
    Calibration::from_intrinsics(
        scene.width,
        scene.height,
        [scene.fx, scene.fy, scene.cx, scene.cy],
        &scene.dist,
    )
}

struct Texture {
    /// The plane's extent (m): the printed area, without the quiet zone.
    width: f64,
    height: f64,
    /// Texels (row-major, top row first).
    cols: usize,
    rows: usize,
    texels: Vec<u8>,
    /// White margin around the printed area (m).
    quiet: f64,
    /// Index into the scene's markers, or `None` for the board.
    marker: Option<usize>,
}

const INK: f64 = 25.0;
const PAPER: f64 = 230.0;

fn texture_from(img: &Mat) -> Result<(usize, usize, Vec<u8>), TrackingError> {
    let (rows, cols) = (img.rows() as usize, img.cols() as usize);
    let mut texels = vec![0u8; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            texels[r * cols + c] = *img.at_2d::<u8>(r as i32, c as i32)?;
        }
    }
    Ok((cols, rows, texels))
}

/// The synthetic camera.
pub struct SyntheticCamera {
    scene: SyntheticScene,
    calib: Calibration,
    rays: Vec<[f64; 2]>,
    textures: Vec<Texture>,
    background: Option<Vec<u8>>,
    frame: usize,
    rng: SplitMix64,
    overrides: std::collections::BTreeMap<u32, Pose>,
}

impl SyntheticCamera {
    /// A camera for `scene`.
    pub fn new(scene: SyntheticScene) -> Result<Self, TrackingError> {
        let calib = calibration(&scene);
        let (w, h) = (scene.width as usize, scene.height as usize);
        // Four rays per pixel, undistorted by OpenCV.
        let offs = [0.25, 0.75];
        let mut pts: Vector<Point2d> = Vector::with_capacity(w * h * 4);
        for y in 0..h {
            for x in 0..w {
                for oy in offs {
                    for ox in offs {
                        pts.push(Point2d::new(
                            x as f64 + ox - 0.5 + 0.5,
                            y as f64 + oy - 0.5 + 0.5,
                        ));
                    }
                }
            }
        }
        // Pixel centres are at integer coordinates in OpenCV; sample at ±0.25 around them.
        let pts: Vector<Point2d> = pts
            .iter()
            .map(|p| Point2d::new(p.x - 0.5, p.y - 0.5))
            .collect();
        let rays: Vec<[f64; 2]> = if calib.dist.iter().all(|d| *d == 0.0) {
            let k = calib.k;
            pts.iter()
                .map(|p| [(p.x - k[(0, 2)]) / k[(0, 0)], (p.y - k[(1, 2)]) / k[(1, 1)]])
                .collect()
        } else {
            // Iterate further than OpenCV's default of 5, which leaves errors of a fraction of a
            // pixel at the edges for moderate distortion.
            let mut und: Vector<Point2d> = Vector::new();
            let criteria = core::TermCriteria::new(
                core::TermCriteria_COUNT + core::TermCriteria_EPS,
                20,
                1e-12,
            )?;
            calib3d::undistort_points_iter(
                &pts,
                &mut und,
                &calib.k_mat()?,
                &calib.dist_mat()?,
                &core::no_array(),
                &core::no_array(),
                criteria,
            )?;
            und.iter().map(|p| [p.x, p.y]).collect()
        };
        let dict = crate::detect::dictionary(&scene.dictionary)?;
        let mut textures = Vec::new();
        for (i, m) in scene.markers.iter().enumerate() {
            let cells = dict.marker_size() as usize + 2;
            let mut img = Mat::default();
            aruco::draw_marker(&dict, m.id as i32, cells as i32, &mut img, 1)?;
            let (cols, rows, texels) = texture_from(&img)?;
            let quiet = m.size / cells as f64;
            textures.push(Texture {
                width: m.size,
                height: m.size,
                cols,
                rows,
                texels,
                quiet,
                marker: Some(i),
            });
        }
        if let Some(b) = &scene.charuco {
            let mut board = aruco::CharucoBoard::create(
                b.squares_x as i32,
                b.squares_y as i32,
                b.square as f32,
                b.marker as f32,
                &dict,
            )?;
            let ppsq = 400; // texels of a tenth of a pixel at working distance
            let mut img = Mat::default();
            board.draw(
                Size::new(b.squares_x as i32 * ppsq, b.squares_y as i32 * ppsq),
                &mut img,
                0,
                1,
            )?;
            let (cols, rows, texels) = texture_from(&img)?;
            let (w, h) = (
                f64::from(b.squares_x) * b.square,
                f64::from(b.squares_y) * b.square,
            );
            textures.push(Texture {
                width: w,
                height: h,
                cols,
                rows,
                texels,
                quiet: b.square * 0.5,
                marker: None,
            });
        }
        let background = match &scene.background_image {
            None => None,
            Some(p) => {
                let img = opencv::imgcodecs::imread(p, opencv::imgcodecs::IMREAD_GRAYSCALE)?;
                if img.empty() {
                    return Err(TrackingError::File {
                        path: p.clone(),
                        message: "cannot read the background image".into(),
                    });
                }
                let mut r = Mat::default();
                imgproc::resize(
                    &img,
                    &mut r,
                    Size::new(w as i32, h as i32),
                    0.0,
                    0.0,
                    imgproc::INTER_AREA,
                )?;
                Some(r.data_bytes()?.to_vec())
            }
        };
        let rng = SplitMix64::new(scene.seed);
        Ok(Self {
            scene,
            calib,
            rays,
            textures,
            background,
            frame: 0,
            rng,
            overrides: std::collections::BTreeMap::new(),
        })
    }

    /// The simulated camera's calibration.
    pub fn calibration(&self) -> &Calibration {
        &self.calib
    }

    /// Every marker's true pose at time `t`.
    pub fn truth_at(&self, t: f64) -> Vec<(u32, Pose)> {
        self.scene
            .markers
            .iter()
            .map(|m| (m.id, self.marker_pose_at(m, t)))
            .collect()
    }

    fn marker_pose_at(&self, m: &SyntheticMarker, t: f64) -> Pose {
        self.overrides
            .get(&m.id)
            .copied()
            .unwrap_or_else(|| pose_at(&m.keyframes, t))
    }

    /// Places marker `id` at `camera_t_marker` from now on, instead of its keyframes (a
    /// mouse-driven probe); `None` returns it to its keyframes.
    pub fn set_marker_pose(&mut self, id: u32, camera_t_marker: Option<Pose>) {
        match camera_t_marker {
            Some(p) => self.overrides.insert(id, p),
            None => self.overrides.remove(&id),
        };
    }

    /// Replaces the background with an 8-bit grey image of the frame size, row-major.
    pub fn set_background(&mut self, grey: Vec<u8>) -> Result<(), TrackingError> {
        let n = self.scene.width as usize * self.scene.height as usize;
        if grey.len() != n {
            return Err(TrackingError::Invalid(format!(
                "background has {} pixels, the frame {}",
                grey.len(),
                n
            )));
        }
        self.background = Some(grey);
        Ok(())
    }

    /// Renders the frame at time `t` (8-bit grey).
    pub fn render(&mut self, t: f64) -> Result<Mat, TrackingError> {
        let (w, h) = (self.scene.width as usize, self.scene.height as usize);
        let planes: Vec<(Matrix3<f64>, Vector3<f64>, &Texture)> = self
            .textures
            .iter()
            .map(|tex| {
                let p = match (tex.marker, &self.scene.charuco) {
                    (Some(i), _) => self.marker_pose_at(&self.scene.markers[i], t),
                    (None, Some(b)) => pose_at(&b.keyframes, t),
                    (None, None) => pose_at(&self.scene.markers[0].keyframes, t),
                };
                (
                    *p.rotation.to_rotation_matrix().matrix(),
                    p.translation.vector,
                    tex,
                )
            })
            .collect();
        let mut out = vec![0u8; w * h];
        for (i, px) in out.iter_mut().enumerate() {
            let bg = self
                .background
                .as_ref()
                .map_or(f64::from(self.scene.background), |b| f64::from(b[i]));
            let mut acc = 0.0;
            for s in 0..4 {
                let [xn, yn] = self.rays[i * 4 + s];
                let d = Vector3::new(xn, yn, 1.0);
                let mut best = (f64::INFINITY, bg);
                for (r, tr, tex) in &planes {
                    let n = r.column(2);
                    let denom = n.dot(&d);
                    if denom.abs() < 1e-12 {
                        continue;
                    }
                    let depth = n.dot(tr) / denom;
                    if depth <= 0.0 || depth >= best.0 {
                        continue;
                    }
                    let local = r.transpose() * (d * depth - tr);
                    let (hw, hh) = (tex.width / 2.0, tex.height / 2.0);
                    if local.x.abs() > hw + tex.quiet || local.y.abs() > hh + tex.quiet {
                        continue;
                    }
                    let value = if denom > 0.0 {
                        0.8 * PAPER // the back of the card
                    } else if local.x.abs() <= hw && local.y.abs() <= hh {
                        let c = (((local.x + hw) / tex.width * tex.cols as f64) as usize)
                            .min(tex.cols - 1);
                        let r = (((hh - local.y) / tex.height * tex.rows as f64) as usize)
                            .min(tex.rows - 1);
                        if tex.texels[r * tex.cols + c] > 127 {
                            PAPER
                        } else {
                            INK
                        }
                    } else {
                        PAPER
                    };
                    best = (depth, value);
                }
                acc += best.1;
            }
            let v = acc / 4.0
                + if self.scene.noise > 0.0 {
                    self.rng.normal() * self.scene.noise
                } else {
                    0.0
                };
            *px = v.round().clamp(0.0, 255.0) as u8;
        }
        let img = Mat::new_rows_cols_with_data(h as i32, w as i32, &out)?.try_clone()?;
        if self.scene.blur > 0.0 {
            let mut b = Mat::default();
            imgproc::gaussian_blur(
                &img,
                &mut b,
                Size::new(0, 0),
                self.scene.blur,
                self.scene.blur,
                core::BORDER_REPLICATE,
            )?;
            return Ok(b);
        }
        Ok(img)
    }

    /// The ids and sizes of the scene's markers.
    pub fn markers(&self) -> Vec<(u32, f64)> {
        self.scene.markers.iter().map(|m| (m.id, m.size)).collect()
    }
}

impl FrameSource for SyntheticCamera {
    fn next_frame(&mut self) -> Result<Option<Frame>, TrackingError> {
        if self.frame >= self.scene.frames {
            return Ok(None);
        }
        let t = self.frame as f64 / self.scene.fps;
        let image = self.render(t)?;
        let f = Frame {
            image,
            name: format!("frame_{:05}", self.frame),
            time: t,
            truth: Some(self.truth_at(t)),
        };
        self.frame += 1;
        Ok(Some(f))
    }
    fn size(&self) -> (u32, u32) {
        (self.scene.width, self.scene.height)
    }
}
