//! The whole frame processor, shared by `rpar track` and the window's camera plugin: grab (or
//! render) a frame, detect the markers of the map with both IPPE poses resolved against the
//! previous frame, undistort the image for display, and hand over a core
//! [`CameraFrame`](rpar_core::camera::CameraFrame). [`TrackingFeed`] implements the core's
//! [`FrameFeed`], so the Bevy side runs it without naming OpenCV.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};
use rpar_core::camera::{CameraFrame, FeedError, FrameFeed, Observation, Pinhole};
use rpar_core::pose::Pose;
use rpar_core::tracking::{MarkerMap, MarkerRole};
use rpar_scene::CameraConfig;

use crate::calib::CalibrationFile;
use crate::source::{CaptureSource, ImageFolder};
use crate::synthetic::SyntheticCamera;
use crate::{Calibration, Detector, Frame, FrameSource, TrackingError};

/// The calibration that frames from `config` will have; `base_dir` resolves relative paths.
/// A calibration file without an image size takes the size of the source's frames (the
/// requested size of a camera); the second value says so, for the caller to tell the user.
pub fn calibration_for(
    config: &CameraConfig,
    base_dir: &Path,
) -> Result<(Calibration, bool), TrackingError> {
    let sized = |file: &str, frames: &dyn Fn() -> Result<(u32, u32), TrackingError>| {
        let f = CalibrationFile::load(&base_dir.join(file))?;
        let (size, from_frames) = match f.size {
            Some(s) => (s, false),
            None => (frames()?, true),
        };
        Ok((f.sized(size.0, size.1)?, from_frames))
    };
    match config {
        CameraConfig::Synthetic(b) => Ok((crate::bench::calibration(b), false)),
        CameraConfig::Device {
            calibration,
            width,
            height,
            ..
        } => sized(calibration, &|| Ok((*width, *height))),
        CameraConfig::Video { path, calibration } => sized(calibration, &|| {
            Ok(CaptureSource::video(&base_dir.join(path))?.size())
        }),
        CameraConfig::Images {
            dir,
            fps,
            calibration,
        } => sized(calibration, &|| {
            Ok(ImageFolder::new(&base_dir.join(dir), *fps)?.size())
        }),
    }
}

/// The pinhole intrinsics of a calibration.
pub fn pinhole(c: &Calibration) -> Pinhole {
    Pinhole {
        width: c.width,
        height: c.height,
        fx: c.k[(0, 0)],
        fy: c.k[(1, 1)],
        cx: c.k[(0, 2)],
        cy: c.k[(1, 2)],
    }
}

/// Detection, pose and display conversion of frames from one calibrated camera.
pub struct Processor {
    calib: Calibration,
    detector: Detector,
    map: MarkerMap,
    previous: BTreeMap<u32, Pose>,
    undistort: Option<(Mat, Mat)>,
    display: bool,
}

impl Processor {
    /// A processor for frames of `calib`'s size; with `display` it also converts each frame to
    /// undistorted RGBA for drawing.
    pub fn new(calib: Calibration, map: MarkerMap, display: bool) -> Result<Self, TrackingError> {
        let detector = Detector::new(&map.dictionary)?;
        let undistort = if display && calib.dist.iter().any(|d| *d != 0.0) {
            let k = calib.k_mat()?;
            let d = calib.dist_mat()?;
            let (mut m1, mut m2) = (Mat::default(), Mat::default());
            calib3d::init_undistort_rectify_map(
                &k,
                &d,
                &opencv::core::no_array(),
                &k,
                Size::new(calib.width as i32, calib.height as i32),
                opencv::core::CV_32FC1,
                &mut m1,
                &mut m2,
            )?;
            Some((m1, m2))
        } else {
            None
        };
        Ok(Self {
            calib,
            detector,
            map,
            previous: BTreeMap::new(),
            undistort,
            display,
        })
    }

    /// The calibration frames must have.
    pub fn calibration(&self) -> &Calibration {
        &self.calib
    }

    /// Detects and poses the map's markers in `frame` and, when displaying, converts it.
    pub fn process(&mut self, index: u64, frame: &Frame) -> Result<CameraFrame, TrackingError> {
        let size = frame.image.size()?;
        self.calib
            .check_size(size.width as u32, size.height as u32)?;
        let t0 = Instant::now();
        let mut observations = Vec::new();
        let mut unmapped = Vec::new();
        for det in self.detector.detect(&frame.image)? {
            let Some(spec) = self.map.by_id(det.id) else {
                unmapped.push((det.id, det.corners));
                continue;
            };
            let obs = crate::detect::marker_pose(
                &det,
                spec.size,
                &self.calib,
                self.previous.get(&det.id),
            )?;
            self.previous.insert(det.id, obs.camera_t_marker);
            observations.push(Observation {
                id: det.id,
                corners: det.corners,
                camera_t_marker: obs.camera_t_marker,
                reproj_px: obs.reproj_px,
            });
        }
        let detect_ms = t0.elapsed().as_secs_f64() * 1e3;
        let rgba = if self.display {
            self.display_rgba(&frame.image)?
        } else {
            Vec::new()
        };
        Ok(CameraFrame {
            index,
            time: frame.time,
            name: frame.name.clone(),
            rgba,
            width: size.width as u32,
            height: size.height as u32,
            observations,
            unmapped,
            detect_ms,
            truth: frame.truth.clone(),
        })
    }

    /// The image undistorted (when the calibration has distortion) as RGBA8 bytes.
    fn display_rgba(&self, image: &Mat) -> Result<Vec<u8>, TrackingError> {
        let undistorted;
        let shown = match &self.undistort {
            Some((m1, m2)) => {
                let mut out = Mat::default();
                imgproc::remap(
                    image,
                    &mut out,
                    m1,
                    m2,
                    imgproc::INTER_LINEAR,
                    opencv::core::BORDER_CONSTANT,
                    opencv::core::Scalar::all(0.0),
                )?;
                undistorted = out;
                &undistorted
            }
            None => image,
        };
        let code = match shown.channels() {
            1 => imgproc::COLOR_GRAY2RGBA,
            3 => imgproc::COLOR_BGR2RGBA,
            _ => imgproc::COLOR_BGRA2RGBA,
        };
        let mut rgba = Mat::default();
        imgproc::cvt_color(shown, &mut rgba, code, 0)?;
        Ok(rgba.data_bytes()?.to_vec())
    }
}

/// Where a feed's frames come from.
enum Source {
    /// A scene's synthetic bench; the probe marker can be moved.
    Bench {
        camera: Box<SyntheticCamera>,
        camera_t_base: Pose,
        probe_id: Option<u32>,
    },
    /// Any other source.
    Other(Box<dyn FrameSource>),
}

/// A frame source and its processor: the feed the camera plugin and `rpar track` run.
pub struct TrackingFeed {
    source: Source,
    processor: Processor,
    index: u64,
    pace: Option<f64>,
}

impl TrackingFeed {
    /// The feed a scene's camera section describes, processed for display.
    pub fn open(
        config: &CameraConfig,
        base_dir: &Path,
        map: &MarkerMap,
        calib: Calibration,
    ) -> Result<Self, TrackingError> {
        let (source, pace) = match config {
            CameraConfig::Synthetic(bench) => (
                Source::Bench {
                    camera: Box::new(crate::bench::camera(bench, map)?),
                    camera_t_base: bench.base_t_camera()?.inverse(),
                    probe_id: map.by_role(MarkerRole::Probe).map(|m| m.id),
                },
                Some(bench.fps),
            ),
            CameraConfig::Device {
                device,
                width,
                height,
                fps,
                ..
            } => (
                Source::Other(Box::new(CaptureSource::camera(
                    device, *width, *height, *fps,
                )?)),
                None,
            ),
            CameraConfig::Video { path, .. } => (
                Source::Other(Box::new(CaptureSource::video(&base_dir.join(path))?)),
                None,
            ),
            CameraConfig::Images { dir, fps, .. } => (
                Source::Other(Box::new(ImageFolder::new(&base_dir.join(dir), *fps)?)),
                Some(*fps),
            ),
        };
        Ok(Self {
            source,
            processor: Processor::new(calib, map.clone(), true)?,
            index: 0,
            pace,
        })
    }

    /// A feed over any source with its own processor (`rpar track`).
    pub fn from_source(source: Box<dyn FrameSource>, processor: Processor) -> Self {
        Self {
            source: Source::Other(source),
            processor,
            index: 0,
            pace: None,
        }
    }

    /// The next processed frame, or `None` at the end of the source.
    pub fn next_processed(&mut self) -> Result<Option<CameraFrame>, TrackingError> {
        let frame = match &mut self.source {
            Source::Bench { camera, .. } => camera.next_frame(),
            Source::Other(s) => s.next_frame(),
        }?;
        let Some(frame) = frame else {
            return Ok(None);
        };
        let out = self.processor.process(self.index, &frame)?;
        self.index += 1;
        Ok(Some(out))
    }
}

impl FrameFeed for TrackingFeed {
    fn next_frame(&mut self) -> Result<Option<CameraFrame>, FeedError> {
        Ok(self.next_processed()?)
    }

    fn pace(&self) -> Option<f64> {
        self.pace
    }

    fn place_probe(&mut self, base_t_probe: &Pose) {
        if let Source::Bench {
            camera,
            camera_t_base,
            probe_id: Some(id),
        } = &mut self.source
        {
            camera.set_marker_pose(*id, Some(*camera_t_base * base_t_probe));
        }
    }
}
