//! The camera part of a scene file: which frame source feeds the view, and its calibration.
//! The synthetic bench is described in the base frame B, since that is what a user arranges.

use nalgebra::{Matrix3, Vector3};
use rpar_core::pose::{self, Pose};
use rpar_core::tracking::{MarkerMap, MarkerRole};
use rpar_tracking::Calibration;
use rpar_tracking::synthetic::{Keyframe, SyntheticMarker, SyntheticScene};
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
            eye: [1.2, -0.8, 0.8],
            target: [0.0, 0.0, 0.2],
            noise: d_noise(),
            blur: d_blur(),
            probe: d_probe(),
            extra_markers: vec![],
        }
    }
}

impl SyntheticBench {
    /// `base_T_camera` (OpenCV axes) looking from `eye` at `target`, image down towards −z.
    pub fn base_t_camera(&self) -> Result<Pose, String> {
        let eye = Vector3::from(self.eye);
        let z = Vector3::from(self.target) - eye;
        if z.norm() < 1e-6 {
            return Err("camera: eye and target must differ".into());
        }
        let z = z.normalize();
        let down = -Vector3::z();
        let y = down - z * down.dot(&z);
        if y.norm() < 1e-6 {
            return Err("camera: the view must not be straight up or down".into());
        }
        let y = y.normalize();
        let x = y.cross(&z);
        let r = nalgebra::Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Ok(Pose::from_parts(
            eye.into(),
            nalgebra::UnitQuaternion::from_rotation_matrix(&r),
        ))
    }

    /// The calibration of the simulated camera.
    pub fn calibration(&self) -> Calibration {
        Calibration::from_intrinsics(
            self.width,
            self.height,
            [self.fx, self.fy, self.cx, self.cy],
            &self.dist,
        )
    }

    /// The tracking crate's synthetic scene: every marker of the bench, posed in the camera
    /// frame, running for ever.
    pub fn scene(&self, map: &MarkerMap) -> Result<SyntheticScene, String> {
        let camera_t_base = self.base_t_camera()?.inverse();
        let key = |base_t: Pose| {
            let p = camera_t_base * base_t;
            let (r, pch, y) = p.rotation.euler_angles();
            Keyframe {
                t: 0.0,
                xyz: p.translation.vector.into(),
                rpy_deg: [r.to_degrees(), pch.to_degrees(), y.to_degrees()],
            }
        };
        let mut markers = Vec::new();
        let mut place = |id: u32, base_t: Pose| -> Result<(), String> {
            let spec = map
                .by_id(id)
                .ok_or_else(|| format!("camera: marker {id} is not in the marker map"))?;
            markers.push(SyntheticMarker {
                id,
                size: spec.size,
                keyframes: vec![key(base_t)],
            });
            Ok(())
        };
        let base = map
            .by_role(MarkerRole::Base)
            .ok_or("markers: the map has no base marker")?;
        place(base.id, Pose::identity())?;
        if let Some(p) = map.by_role(MarkerRole::Probe) {
            place(p.id, self.probe.pose())?;
        }
        for m in &self.extra_markers {
            place(m.id, m.pose.pose())?;
        }
        Ok(SyntheticScene {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            dist: self.dist.clone(),
            fps: self.fps,
            frames: usize::MAX,
            dictionary: map.dictionary.clone(),
            noise: self.noise,
            blur: self.blur,
            background: 110,
            background_image: None,
            seed: 7,
            markers,
            charuco: None,
        })
    }

    /// The bench seen by the camera, grey, row-major: a cutting mat on the bench top (z = 0)
    /// with a 10 cm grid, the floor below it, a wall behind.
    pub fn background(&self) -> Result<Vec<u8>, String> {
        let base_t_cam = self.base_t_camera()?;
        let k = self.calibration();
        let (fx, fy, cx, cy) = (k.k[(0, 0)], k.k[(1, 1)], k.k[(0, 2)], k.k[(1, 2)]);
        let r = base_t_cam.rotation.to_rotation_matrix();
        let o = base_t_cam.translation.vector;
        let (w, h) = (self.width as usize, self.height as usize);
        let mut out = vec![0u8; w * h];
        for v in 0..h {
            for u in 0..w {
                let d = r * Vector3::new((u as f64 - cx) / fx, (v as f64 - cy) / fy, 1.0);
                out[v * w + u] = shade(&o, &d);
            }
        }
        Ok(out)
    }
}

/// The grey level of the bench scene along a ray from `o` in direction `d` (base frame).
fn shade(o: &Vector3<f64>, d: &Vector3<f64>) -> u8 {
    const BENCH: (f64, f64, f64, f64) = (-0.45, 1.2, -0.75, 0.75);
    if d.z < -1e-9 {
        let s = -o.z / d.z;
        let p = o + d * s;
        if p.x > BENCH.0 && p.x < BENCH.1 && p.y > BENCH.2 && p.y < BENCH.3 {
            let near_line = |c: f64| {
                let f = (c / 0.1).rem_euclid(1.0);
                f.min(1.0 - f) * 0.1 < 0.0015
            };
            let edge = (p.x - BENCH.0)
                .min(BENCH.1 - p.x)
                .min(p.y - BENCH.2)
                .min(BENCH.3 - p.y);
            return if edge < 0.02 {
                70
            } else if near_line(p.x) || near_line(p.y) {
                118
            } else {
                150
            };
        }
        let floor = -0.8;
        if o.z > floor {
            let s = (floor - o.z) / d.z;
            let p = o + d * s;
            if p.x < 3.0 {
                return 60 + ((p.x * 4.0).floor().rem_euclid(2.0) * 8.0) as u8;
            }
        }
    }
    95
}
