//! What a scene's camera and probe sections make for the plugins: the frame source the camera
//! plugin opens and the probe's tool frame. Used at start-up (`app::insert_scene`) and on a
//! Load (`scene_apply::reload`).

use rpar_camera::{CameraSource, FeedSpec};
use rpar_robot::ProbeTool;
use rpar_scene::{CameraConfig, Scene};
use rpar_tracking::feed::{TrackingFeed, calibration_for, pinhole};

/// The frame source of a scene's camera section: the OpenCV processor of `rpar_tracking`,
/// opened on the camera plugin's worker thread.
pub fn camera_source(scene: &Scene) -> CameraSource {
    let config = scene.file.camera.clone();
    let dir = scene.dir.clone();
    let map = scene.map.clone();
    CameraSource::new(
        calibration_for(&config, &dir)
            .map(|(calib, from_frames)| {
                if from_frames {
                    eprintln!("{}", size_note(&config, &calib));
                }
                calib
            })
            .map(|calib| FeedSpec {
                description: describe(&config),
                pinhole: pinhole(&calib),
                synthetic_probe: match &config {
                    CameraConfig::Synthetic(b) => Some(b.probe.pose()),
                    _ => None,
                },
                open: Box::new(move || {
                    let feed = TrackingFeed::open(&config, &dir, &map, calib)?;
                    Ok(Box::new(feed) as Box<dyn rpar_core::camera::FrameFeed>)
                }),
            })
            .map_err(Into::into),
    )
}

/// What the user is told when a calibration file has no image size.
pub fn size_note(config: &CameraConfig, calib: &rpar_tracking::Calibration) -> String {
    let file = match config {
        CameraConfig::Device { calibration, .. }
        | CameraConfig::Video { calibration, .. }
        | CameraConfig::Images { calibration, .. } => calibration.as_str(),
        CameraConfig::Synthetic(_) => "the synthetic camera",
    };
    format!(
        "rpar: {file} gives no image size; using the frames' {}×{}",
        calib.width, calib.height
    )
}

fn describe(c: &CameraConfig) -> String {
    match c {
        CameraConfig::Synthetic(b) => format!("synthetic {}×{}", b.width, b.height),
        CameraConfig::Device { device, .. } => format!("camera {device}"),
        CameraConfig::Video { path, .. } => format!("video {path}"),
        CameraConfig::Images { dir, .. } => format!("images {dir}"),
    }
}

/// The probe's tool: at the marker map's probe tip, or the scene's own `probe_T_tool`.
pub fn probe_tool(scene: &Scene) -> ProbeTool {
    let tip = scene
        .map
        .by_role(rpar_core::tracking::MarkerRole::Probe)
        .and_then(|m| m.tip)
        .map_or(nalgebra::Vector3::zeros(), nalgebra::Vector3::from);
    let mut tool = ProbeTool::at_tip(&tip);
    if let Some(p) = scene.probe_tool {
        tool.probe_t_tool = p;
    }
    tool
}
