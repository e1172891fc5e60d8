//! The synthetic camera's description, the one the renderer (`rpar_tracking::synthetic`)
//! takes: image size, intrinsics and distortion, noise and blur, and every marker (and an
//! optional ChArUco board) with its trajectory in the camera frame. A synthetic camera file
//! (`rpar synth`, `rpar track --synthetic`) is one written out; a scene file's
//! [`SyntheticBench`] (markers placed in the base frame B, the camera looking from an eye at a
//! target) resolves to one by [`SyntheticScene::from_bench`].

use std::path::{Path, PathBuf};

use rpar_core::pose::{self, Pose};
use rpar_core::tracking::MarkerMap;
use serde::{Deserialize, Serialize};

use crate::camera::{BenchError, SyntheticBench};

/// A synthetic camera file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SyntheticError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not RON for a synthetic camera.
    #[error(transparent)]
    Syntax(#[from] rpar_core::io::RonError),
    /// A value is outside what it may be.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// A pose at a time: `camera_T_marker` keyframe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Time (s).
    pub t: f64,
    /// Translation in the camera frame (m; x right, y down, z forward).
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (degrees), `R = Rz·Ry·Rx`.
    pub rpy_deg: [f64; 3],
}

/// A marker of the synthetic scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticMarker {
    /// Dictionary id.
    pub id: u32,
    /// Side of the black square (m).
    pub size: f64,
    /// Trajectory; interpolated linearly (slerp for rotation), held before the first and after
    /// the last keyframe.
    pub keyframes: Vec<Keyframe>,
    /// Width of the white quiet zone around it (m); by default one cell of its bitmap. On a
    /// board it is half the gap to the next marker, so that neighbours do not overlap.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quiet: Option<f64>,
}

/// A box that hides what is behind it (a hand over the markers): its size and its trajectory,
/// the box centred on the keyframes' poses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticOccluder {
    /// Edge lengths along its x, y and z (m).
    pub size: [f64; 3],
    /// Grey level (0–255).
    #[serde(default = "default_skin")]
    pub grey: u8,
    /// Trajectory, as for a marker.
    pub keyframes: Vec<Keyframe>,
}

fn default_skin() -> u8 {
    175
}

/// A synthetic camera scene file (RON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticScene {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal lengths and principal point (px).
    pub fx: f64,
    /// See `fx`.
    pub fy: f64,
    /// See `fx`.
    pub cx: f64,
    /// See `fx`.
    pub cy: f64,
    /// Distortion `(k1, k2, p1, p2, k3)`.
    #[serde(default)]
    pub dist: Vec<f64>,
    /// Frames per second.
    pub fps: f64,
    /// Number of frames.
    pub frames: usize,
    /// ArUco dictionary.
    pub dictionary: String,
    /// Sensor noise (grey levels, standard deviation).
    #[serde(default)]
    pub noise: f64,
    /// Gaussian blur (px, standard deviation; 0 for none).
    #[serde(default)]
    pub blur: f64,
    /// Background grey level (0–255).
    #[serde(default = "default_background")]
    pub background: u8,
    /// An optional background image, resized to the frame.
    #[serde(default)]
    pub background_image: Option<String>,
    /// Random seed for the noise.
    #[serde(default)]
    pub seed: u64,
    /// The markers.
    pub markers: Vec<SyntheticMarker>,
    /// An optional ChArUco board, for calibration images.
    #[serde(default)]
    pub charuco: Option<SyntheticBoard>,
    /// Boxes that hide the markers behind them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub occluders: Vec<SyntheticOccluder>,
}

/// A ChArUco board in the synthetic scene (OpenCV's layout for its dictionary).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticBoard {
    /// Squares along x.
    pub squares_x: u32,
    /// Squares along y.
    pub squares_y: u32,
    /// Square side (m).
    pub square: f64,
    /// Marker side (m).
    pub marker: f64,
    /// Trajectory of the board's centre (`camera_T_board`, board face along its z).
    pub keyframes: Vec<Keyframe>,
}

fn default_background() -> u8 {
    128
}

impl SyntheticScene {
    /// Parses a synthetic camera file; `path` names the source in errors.
    pub fn from_ron_str(text: &str, path: &Path) -> Result<Self, SyntheticError> {
        let s: Self = rpar_core::io::from_ron(text, path, "a synthetic camera scene")?;
        let bad = |message: String| SyntheticError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if s.width < 16 || s.height < 16 || !(positive(s.fx) && positive(s.fy) && positive(s.fps)) {
            return Err(bad("width, height, fx, fy and fps must be positive".into()));
        }
        for (i, m) in s.markers.iter().enumerate() {
            if !positive(m.size) || m.keyframes.is_empty() {
                return Err(bad(format!(
                    "markers[{i}]: expected a size > 0 m and at least one keyframe"
                )));
            }
        }
        if let Some(b) = &s.charuco
            && (b.squares_x < 2
                || b.squares_y < 2
                || !positive(b.square)
                || !(positive(b.marker) && b.marker < b.square)
                || b.keyframes.is_empty())
        {
            return Err(bad(
                "charuco: expected at least 2×2 squares, 0 < marker < square, and a keyframe"
                    .into(),
            ));
        }
        if s.markers.is_empty() && s.charuco.is_none() {
            return Err(bad(
                "markers: expected at least one marker or a charuco board".into(),
            ));
        }
        Ok(s)
    }

    /// Loads a synthetic camera file.
    pub fn load(path: &Path) -> Result<Self, SyntheticError> {
        let text = std::fs::read_to_string(path).map_err(|source| SyntheticError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_ron_str(&text, path)
    }

    /// The synthetic camera of a scene file's bench: every marker of the bench, posed in the
    /// camera frame, running for ever over the rendered bench.
    pub fn from_bench(bench: &SyntheticBench, map: &MarkerMap) -> Result<Self, BenchError> {
        let camera_t_base = bench.base_t_camera()?.inverse();
        let markers = bench
            .placements(map)?
            .into_iter()
            .map(|m| {
                let p = camera_t_base * m.base_t_marker;
                let (r, pch, y) = p.rotation.euler_angles();
                SyntheticMarker {
                    id: m.id,
                    size: m.size,
                    keyframes: vec![Keyframe {
                        t: 0.0,
                        xyz: p.translation.vector.into(),
                        rpy_deg: [r.to_degrees(), pch.to_degrees(), y.to_degrees()],
                    }],
                    quiet: m.quiet,
                }
            })
            .collect();
        let occluders = bench
            .occluder
            .iter()
            .map(|o| occluder_keyframes(o, &camera_t_base))
            .collect();
        Ok(Self {
            width: bench.width,
            height: bench.height,
            fx: bench.fx,
            fy: bench.fy,
            cx: bench.cx,
            cy: bench.cy,
            dist: bench.dist.clone(),
            fps: bench.fps,
            frames: usize::MAX,
            dictionary: map.dictionary.clone(),
            noise: bench.noise,
            blur: bench.blur,
            background: 110,
            background_image: None,
            seed: 7,
            markers,
            charuco: None,
            occluders,
        })
    }
}

/// The bench's occluder in the camera frame: a keyframe at each turn, for an hour of video.
fn occluder_keyframes(o: &crate::camera::BenchOccluder, camera_t_base: &Pose) -> SyntheticOccluder {
    let (r, p, y) = camera_t_base.rotation.euler_angles();
    let rpy_deg = [r.to_degrees(), p.to_degrees(), y.to_degrees()];
    let sweep = o.sweep_s.max(1e-3);
    let turns = (3600.0 / sweep).ceil() as usize;
    let keyframes = (0..=turns)
        .map(|i| {
            let t = i as f64 * sweep;
            let c = o.centre_at(t);
            let xyz = (camera_t_base * nalgebra::Point3::from(c)).coords.into();
            Keyframe { t, xyz, rpy_deg }
        })
        .collect();
    SyntheticOccluder {
        size: o.size,
        grey: default_skin(),
        keyframes,
    }
}

/// `camera_T_marker` at time `t` from keyframes.
pub fn pose_at(keys: &[Keyframe], t: f64) -> Pose {
    let pose_of = |k: &Keyframe| pose::from_xyz_rpy(k.xyz, k.rpy_deg.map(f64::to_radians));
    let Some(first) = keys.first() else {
        return Pose::identity();
    };
    if t <= first.t || keys.len() == 1 {
        return pose_of(first);
    }
    for w in keys.windows(2) {
        if t <= w[1].t {
            let f = ((t - w[0].t) / (w[1].t - w[0].t).max(1e-12)).clamp(0.0, 1.0);
            let (a, b) = (pose_of(&w[0]), pose_of(&w[1]));
            let p = a.translation.vector.lerp(&b.translation.vector, f);
            return Pose::from_parts(p.into(), a.rotation.slerp(&b.rotation, f));
        }
    }
    pose_of(&keys[keys.len() - 1])
}
