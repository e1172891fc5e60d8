//! The frame source on its own thread: it grabs (or renders) a frame, detects the markers of the
//! map with both IPPE poses resolved against the previous frame, undistorts the image for
//! display, and hands the newest result to the app. The app never waits for it.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};
use rpar_core::pose::Pose;
use rpar_core::tracking::{MarkerMap, MarkerRole};
use rpar_tracking::source::{CaptureSource, ImageFolder};
use rpar_tracking::synthetic::SyntheticCamera;
use rpar_tracking::{Calibration, Detector, FrameSource, TrackingError};

use crate::config::CameraConfig;

/// One marker seen in one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// Marker id.
    pub id: u32,
    /// Corner pixels in OpenCV order (distorted image).
    pub corners: [[f64; 2]; 4],
    /// `camera_T_marker` (OpenCV axes), the IPPE solution consistent with the previous frame.
    pub camera_t_marker: Pose,
    /// RMS reprojection error of that pose (px).
    pub reproj_px: f64,
}

/// A processed frame.
pub struct CameraFrame {
    /// Frame number from the start.
    pub index: u64,
    /// Capture time (s) from the first frame.
    pub time: f64,
    /// Undistorted image, RGBA8, row-major.
    pub rgba: Vec<u8>,
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// The markers of the map found in it.
    pub observations: Vec<Observation>,
    /// Time spent detecting and posing (ms).
    pub detect_ms: f64,
    /// For synthetic frames, every marker's true `camera_T_marker`.
    pub truth: Option<Vec<(u32, Pose)>>,
}

/// What the worker reports.
pub enum FeedEvent {
    /// A new frame.
    Frame(Box<CameraFrame>),
    /// The source has no more frames (end of a video or folder).
    Ended,
    /// The source failed; the message says why.
    Failed(String),
}

/// What the app can tell the worker.
#[derive(Clone, Debug)]
pub enum FeedCommand {
    /// Synthetic camera only: place the probe marker at `base_T_probe`.
    SetProbe(Pose),
    /// Stop the thread.
    Stop,
}

/// The app's end of a running feed.
pub struct FeedHandle {
    /// Frames and status.
    pub events: Receiver<FeedEvent>,
    /// Commands.
    pub commands: Sender<FeedCommand>,
}

/// The calibration that frames from `config` will have. `base_dir` resolves relative paths.
pub fn calibration_for(config: &CameraConfig, base_dir: &Path) -> Result<Calibration, String> {
    let load = |p: &str| Calibration::load(&base_dir.join(p)).map_err(|e| e.to_string());
    match config {
        CameraConfig::Synthetic(b) => Ok(b.calibration()),
        CameraConfig::Device { calibration, .. }
        | CameraConfig::Video { calibration, .. }
        | CameraConfig::Images { calibration, .. } => load(calibration),
    }
}

/// Starts the worker thread for `config`.
pub fn start(
    config: CameraConfig,
    base_dir: &Path,
    map: MarkerMap,
    calib: Calibration,
) -> Result<FeedHandle, String> {
    let (ev_tx, ev_rx) = mpsc::sync_channel::<FeedEvent>(2);
    let (cmd_tx, cmd_rx) = mpsc::channel::<FeedCommand>();
    let base_dir = base_dir.to_path_buf();
    std::thread::Builder::new()
        .name("rpar-camera".into())
        .spawn(move || {
            if let Err(e) = run(&config, &base_dir, &map, &calib, &ev_tx, &cmd_rx) {
                let _ = ev_tx.send(FeedEvent::Failed(e));
            }
        })
        .map_err(|e| format!("cannot start the camera thread: {e}"))?;
    Ok(FeedHandle {
        events: ev_rx,
        commands: cmd_tx,
    })
}

enum Source {
    Synthetic {
        camera: Box<SyntheticCamera>,
        camera_t_base: Pose,
        probe_id: Option<u32>,
    },
    Other(Box<dyn FrameSource>),
}

fn open(config: &CameraConfig, base_dir: &Path, map: &MarkerMap) -> Result<Source, String> {
    let e = |e: TrackingError| e.to_string();
    Ok(match config {
        CameraConfig::Synthetic(bench) => {
            let mut camera = SyntheticCamera::new(bench.scene(map)?).map_err(e)?;
            camera.set_background(bench.background()?).map_err(e)?;
            Source::Synthetic {
                camera: Box::new(camera),
                camera_t_base: bench.base_t_camera()?.inverse(),
                probe_id: map.by_role(MarkerRole::Probe).map(|m| m.id),
            }
        }
        CameraConfig::Device {
            device,
            width,
            height,
            fps,
            ..
        } => Source::Other(Box::new(
            CaptureSource::camera(device, *width, *height, *fps).map_err(e)?,
        )),
        CameraConfig::Video { path, .. } => Source::Other(Box::new(
            CaptureSource::video(&base_dir.join(path)).map_err(e)?,
        )),
        CameraConfig::Images { dir, fps, .. } => Source::Other(Box::new(
            ImageFolder::new(&base_dir.join(dir), *fps).map_err(e)?,
        )),
    })
}

fn run(
    config: &CameraConfig,
    base_dir: &Path,
    map: &MarkerMap,
    calib: &Calibration,
    events: &SyncSender<FeedEvent>,
    commands: &Receiver<FeedCommand>,
) -> Result<(), String> {
    let mut source = open(config, base_dir, map)?;
    let e = |e: TrackingError| e.to_string();
    let detector = Detector::new(&map.dictionary).map_err(e)?;
    let mut processor = Processor::new(calib.clone(), detector, map.clone())?;
    let pace = match config {
        CameraConfig::Synthetic(b) => Some(b.fps),
        CameraConfig::Images { fps, .. } => Some(*fps),
        _ => None,
    };
    let start = Instant::now();
    let mut index = 0u64;
    let mut ended = false;
    loop {
        for cmd in commands.try_iter() {
            match cmd {
                FeedCommand::Stop => return Ok(()),
                FeedCommand::SetProbe(base_t_probe) => {
                    if let Source::Synthetic {
                        camera,
                        camera_t_base,
                        probe_id: Some(id),
                    } = &mut source
                    {
                        camera.set_marker_pose(*id, Some(*camera_t_base * base_t_probe));
                    }
                }
            }
        }
        if ended {
            std::thread::sleep(Duration::from_millis(50));
            continue;
        }
        let frame = match &mut source {
            Source::Synthetic { camera, .. } => camera.next_frame(),
            Source::Other(s) => s.next_frame(),
        }
        .map_err(e)?;
        let Some(frame) = frame else {
            ended = true;
            if events.send(FeedEvent::Ended).is_err() {
                return Ok(());
            }
            continue;
        };
        let processed = processor.process(index, &frame)?;
        index += 1;
        match events.try_send(FeedEvent::Frame(Box::new(processed))) {
            Ok(()) | Err(TrySendError::Full(_)) => {}
            Err(TrySendError::Disconnected(_)) => return Ok(()),
        }
        if let Some(fps) = pace {
            let due = start + Duration::from_secs_f64(index as f64 / fps.max(0.1));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
    }
}

/// Detection, pose and display conversion of frames from one calibrated camera.
pub struct Processor {
    calib: Calibration,
    detector: Detector,
    map: MarkerMap,
    previous: BTreeMap<u32, Pose>,
    undistort: Option<(Mat, Mat)>,
}

impl Processor {
    /// A processor for frames of `calib`'s size.
    pub fn new(calib: Calibration, detector: Detector, map: MarkerMap) -> Result<Self, String> {
        let e = |e: opencv::Error| e.to_string();
        let undistort = if calib.dist.iter().any(|d| *d != 0.0) {
            let k = calib.k_mat().map_err(|e| e.to_string())?;
            let d = calib.dist_mat().map_err(|e| e.to_string())?;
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
            )
            .map_err(e)?;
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
        })
    }

    /// Detects and poses the map's markers in `frame` and converts it for display.
    pub fn process(
        &mut self,
        index: u64,
        frame: &rpar_tracking::Frame,
    ) -> Result<CameraFrame, String> {
        let e = |e: TrackingError| e.to_string();
        let cv = |e: opencv::Error| e.to_string();
        let size = frame.image.size().map_err(cv)?;
        self.calib
            .check_size(size.width as u32, size.height as u32)
            .map_err(e)?;
        let t0 = Instant::now();
        let mut observations = Vec::new();
        for det in self.detector.detect(&frame.image).map_err(e)? {
            let Some(spec) = self.map.by_id(det.id) else {
                continue;
            };
            let obs = rpar_tracking::detect::marker_pose(
                &det,
                spec.size,
                &self.calib,
                self.previous.get(&det.id),
            )
            .map_err(e)?;
            self.previous.insert(det.id, obs.camera_t_marker);
            observations.push(Observation {
                id: det.id,
                corners: det.corners,
                camera_t_marker: obs.camera_t_marker,
                reproj_px: obs.reproj_px,
            });
        }
        let detect_ms = t0.elapsed().as_secs_f64() * 1e3;
        let shown = match &self.undistort {
            Some((m1, m2)) => {
                let mut out = Mat::default();
                imgproc::remap(
                    &frame.image,
                    &mut out,
                    m1,
                    m2,
                    imgproc::INTER_LINEAR,
                    opencv::core::BORDER_CONSTANT,
                    opencv::core::Scalar::all(0.0),
                )
                .map_err(cv)?;
                out
            }
            None => frame.image.try_clone().map_err(cv)?,
        };
        let code = match shown.channels() {
            1 => imgproc::COLOR_GRAY2RGBA,
            3 => imgproc::COLOR_BGR2RGBA,
            _ => imgproc::COLOR_BGRA2RGBA,
        };
        let mut rgba = Mat::default();
        imgproc::cvt_color(&shown, &mut rgba, code, 0).map_err(cv)?;
        let rgba = rgba.data_bytes().map_err(cv)?.to_vec();
        Ok(CameraFrame {
            index,
            time: frame.time,
            rgba,
            width: size.width as u32,
            height: size.height as u32,
            observations,
            detect_ms,
            truth: frame.truth.clone(),
        })
    }
}
