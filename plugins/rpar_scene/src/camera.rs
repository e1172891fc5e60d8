//! The camera part of a scene file: which frame source feeds the view, and its calibration
//! file. The synthetic bench is described in the base frame B, since that is what a user
//! arranges; `rpar_tracking` renders it.

use nalgebra::Vector3;
use rpar_core::pose::{self, Pose};
use rpar_core::tracking::{MarkerMap, MarkerRole};
use serde::{Deserialize, Serialize};

/// A pose written as position (m) and roll-pitch-yaw (degrees, `Rz·Ry·Rx`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Position (m).
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (degrees).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

impl PoseSpec {
    /// The spec of a pose (roll-pitch-yaw from the rotation).
    pub fn from_pose(p: &Pose) -> Self {
        let (r, pi, y) = p.rotation.euler_angles();
        let t = p.translation.vector;
        Self {
            xyz: [t.x, t.y, t.z],
            rpy_deg: [r.to_degrees(), pi.to_degrees(), y.to_degrees()],
        }
    }

    /// As a pose.
    pub fn pose(&self) -> Pose {
        pose::from_xyz_rpy(self.xyz, self.rpy_deg.map(f64::to_radians))
    }
}

/// Where frames come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum CameraConfig {
    /// The built-in synthetic camera looking at a bench; needs no hardware.
    Synthetic(SyntheticBench),
    /// A V4L2 camera by index (`"0"`) or path (`"/dev/video2"`).
    Device {
        /// Index or path.
        device: String,
        /// Requested width (px).
        width: u32,
        /// Requested height (px).
        height: u32,
        /// Requested frame rate.
        fps: f64,
        /// OpenCV calibration file (YAML or XML).
        calibration: String,
    },
    /// A video file, played once.
    Video {
        /// The file.
        path: String,
        /// OpenCV calibration file.
        calibration: String,
    },
    /// A folder of images, in name order.
    Images {
        /// The folder.
        dir: String,
        /// Playback rate.
        fps: f64,
        /// OpenCV calibration file.
        calibration: String,
    },
}

/// `p`, relative to `dir`, as an absolute path (canonical when it exists); empty and absolute
/// paths are kept.
pub fn absolute(dir: &std::path::Path, p: &str) -> String {
    if p.is_empty() || std::path::Path::new(p).is_absolute() {
        return p.to_string();
    }
    let joined = dir.join(p);
    joined
        .canonicalize()
        .unwrap_or(joined)
        .to_string_lossy()
        .into_owned()
}

impl CameraConfig {
    /// The same source with its file paths (relative to `dir`) made absolute, so that the config
    /// can be written into a scene file elsewhere.
    pub fn rebased(&self, dir: &std::path::Path) -> Self {
        let abs = |p: &String| absolute(dir, p);
        match self {
            Self::Synthetic(b) => Self::Synthetic(b.clone()),
            Self::Device {
                device,
                width,
                height,
                fps,
                calibration,
            } => Self::Device {
                device: device.clone(),
                width: *width,
                height: *height,
                fps: *fps,
                calibration: abs(calibration),
            },
            Self::Video { path, calibration } => Self::Video {
                path: abs(path),
                calibration: abs(calibration),
            },
            Self::Images {
                dir: d,
                fps,
                calibration,
            } => Self::Images {
                dir: abs(d),
                fps: *fps,
                calibration: abs(calibration),
            },
        }
    }
}

/// A static extra marker on the synthetic bench.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchMarker {
    /// Marker id (its size comes from the marker map).
    pub id: u32,
    /// `base_T_marker`.
    pub pose: PoseSpec,
}

fn d_width() -> u32 {
    640
}
fn d_height() -> u32 {
    480
}
fn d_f() -> f64 {
    600.0
}
fn d_cx() -> f64 {
    319.5
}
fn d_cy() -> f64 {
    239.5
}
fn d_fps() -> f64 {
    30.0
}
fn d_realtime() -> bool {
    true
}
fn is_true(b: &bool) -> bool {
    *b
}
fn d_noise() -> f64 {
    1.0
}
fn d_blur() -> f64 {
    0.5
}
fn d_probe() -> PoseSpec {
    PoseSpec {
        xyz: [0.35, 0.0, 0.45],
        rpy_deg: [0.0, 0.0, 0.0],
    }
}

/// The synthetic camera of a bench: camera placement in the base frame, intrinsics, and the
/// markers it sees (base marker B at the origin, the probe, any extras).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticBench {
    /// Image width (px).
    #[serde(default = "d_width")]
    pub width: u32,
    /// Image height (px).
    #[serde(default = "d_height")]
    pub height: u32,
    /// Focal length x (px).
    #[serde(default = "d_f")]
    pub fx: f64,
    /// Focal length y (px).
    #[serde(default = "d_f")]
    pub fy: f64,
    /// Principal point x (px).
    #[serde(default = "d_cx")]
    pub cx: f64,
    /// Principal point y (px).
    #[serde(default = "d_cy")]
    pub cy: f64,
    /// Distortion `k1 k2 p1 p2 k3` (empty: none).
    #[serde(default)]
    pub dist: Vec<f64>,
    /// Frame rate.
    #[serde(default = "d_fps")]
    pub fps: f64,
    /// Frames come `1/fps` of wall time apart (`true`, as a camera would), or as fast as the
    /// app takes them, still stamped `1/fps` apart (`false`: a replay faster than real time, for
    /// scripted runs and tests that wait for frames rather than for the clock).
    #[serde(default = "d_realtime", skip_serializing_if = "is_true")]
    pub realtime: bool,
    /// The camera centre in the base frame (m).
    pub eye: [f64; 3],
    /// The point the camera looks at, in the base frame (m).
    pub target: [f64; 3],
    /// Sensor noise (grey levels, 1 σ).
    #[serde(default = "d_noise")]
    pub noise: f64,
    /// Gaussian blur σ (px).
    #[serde(default = "d_blur")]
    pub blur: f64,
    /// The probe marker's starting pose `base_T_probe`.
    #[serde(default = "d_probe")]
    pub probe: PoseSpec,
    /// Further static markers.
    #[serde(default)]
    pub extra_markers: Vec<BenchMarker>,
    /// A box moving back and forth over the bench (a hand over the base board).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub occluder: Option<BenchOccluder>,
}

/// A hand-sized box that moves back and forth between two points of the base frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchOccluder {
    /// Edge lengths along B's x, y and z (m).
    #[serde(default = "d_hand")]
    pub size: [f64; 3],
    /// Where its centre starts, in B (m).
    pub from: [f64; 3],
    /// Where its centre turns back, in B (m).
    pub to: [f64; 3],
    /// Time for one way (s).
    #[serde(default = "d_sweep")]
    pub sweep_s: f64,
}

fn d_hand() -> [f64; 3] {
    [0.09, 0.18, 0.03]
}
fn d_sweep() -> f64 {
    3.0
}

impl Default for SyntheticBench {
    /// A 640×480 camera 1.6 m from B, up and to the right, looking at the robot's workspace.
    fn default() -> Self {
        Self {
            width: d_width(),
            height: d_height(),
            fx: d_f(),
            fy: d_f(),
            cx: d_cx(),
            cy: d_cy(),
            dist: vec![],
            fps: d_fps(),
            realtime: true,
            eye: [1.2, -0.8, 0.8],
            target: [0.0, 0.0, 0.2],
            noise: d_noise(),
            blur: d_blur(),
            probe: d_probe(),
            extra_markers: vec![],
            occluder: None,
        }
    }
}

/// Why a synthetic bench cannot be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// The camera's eye and target coincide, or it looks straight up or down.
    #[error("camera: {0}")]
    View(&'static str),
    /// A marker of the bench is not in the marker map.
    #[error("camera: marker {0} is not in the marker map")]
    UnknownMarker(u32),
    /// The marker map has no base marker.
    #[error("markers: the map has no base marker")]
    NoBase,
}

/// One marker placed on the bench: id, side (m) and `base_T_marker`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Marker id.
    pub id: u32,
    /// Side of the black square (m), from the marker map.
    pub size: f64,
    /// `base_T_marker`.
    pub base_t_marker: Pose,
    /// For a marker of a board, the white around it (m): half the gap to its neighbours.
    pub quiet: Option<f64>,
}

impl BenchOccluder {
    /// Its centre in B at time `t`: from `from` to `to` and back, at constant speed.
    pub fn centre_at(&self, t: f64) -> [f64; 3] {
        let period = self.sweep_s.max(1e-3);
        let phase = (t / period).rem_euclid(2.0);
        let f = if phase <= 1.0 { phase } else { 2.0 - phase };
        std::array::from_fn(|k| self.from[k] + (self.to[k] - self.from[k]) * f)
    }
}

impl SyntheticBench {
    /// `base_T_camera` (OpenCV axes) looking from `eye` at `target`, image down towards −z.
    pub fn base_t_camera(&self) -> Result<Pose, BenchError> {
        pose::looking_at(&Vector3::from(self.eye), &Vector3::from(self.target))
            .map_err(BenchError::View)
    }

    /// Every marker on the bench: base marker B at the origin, the probe at its starting pose,
    /// the extras; each must be in `map`.
    pub fn placements(&self, map: &MarkerMap) -> Result<Vec<Placement>, BenchError> {
        let place = |id: u32, base_t_marker: Pose| {
            map.by_id(id)
                .map(|spec| Placement {
                    id,
                    size: spec.size,
                    base_t_marker,
                    quiet: None,
                })
                .ok_or(BenchError::UnknownMarker(id))
        };
        let mut out = match (map.by_role(MarkerRole::Base), map.base_board()) {
            (Some(base), _) => vec![place(base.id, Pose::identity())?],
            (None, Some(board)) => {
                let g = board
                    .geometry("boards")
                    .map_err(|_| BenchError::UnknownMarker(board.id))?;
                let quiet = g.least_gap().map(|gap| gap / 2.0);
                let base_t_board = g.origin.inverse();
                g.marker_frames
                    .iter()
                    .zip(&g.markers)
                    .map(|((size, board_t_marker), m)| Placement {
                        id: m.id,
                        size: *size,
                        base_t_marker: base_t_board * board_t_marker,
                        quiet,
                    })
                    .collect()
            }
            (None, None) => return Err(BenchError::NoBase),
        };
        if let Some(p) = map.by_role(MarkerRole::Probe) {
            out.push(place(p.id, self.probe.pose())?);
        }
        for m in &self.extra_markers {
            out.push(place(m.id, m.pose.pose())?);
        }
        Ok(out)
    }
}
