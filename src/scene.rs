//! Scene files (`scenes/*.ron`): the robot and its placement, the camera source, the marker map,
//! tracking settings and the probe tool. Versioned; relative paths are relative to the scene
//! file. Errors name the file, line, column and what was expected.

use std::path::{Path, PathBuf};

use rpar_camera::{CameraConfig, PoseSpec};
use rpar_core::pose::Pose;
use rpar_core::robot::{Joints, RobotModel};
use rpar_core::tracking::{MarkerMap, TrackSettings};
use serde::{Deserialize, Serialize};

/// The scene format version this build reads.
pub const SCENE_VERSION: u32 = 1;

/// The robot of a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// A built-in name (`puma560`, `irb120`, `kr6r900`) or a robot file.
    pub name: String,
    /// `base_T_robot`: where the robot's base frame sits on marker B (default: the robot file's).
    #[serde(default)]
    pub mount: Option<PoseSpec>,
    /// Starting joints in degrees (default: the robot's home).
    #[serde(default)]
    pub start_deg: Option<Vec<f64>>,
}

fn default_markers() -> String {
    "../assets/markers/default.ron".into()
}

/// A scene file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Format version, [`SCENE_VERSION`].
    pub version: u32,
    /// What the scene shows.
    #[serde(default)]
    pub title: String,
    /// The robot at the base.
    pub robot: RobotSpec,
    /// Further robot files offered in the chooser beside the built-ins.
    #[serde(default)]
    pub robot_files: Vec<String>,
    /// The camera.
    pub camera: CameraConfig,
    /// The marker map file.
    #[serde(default = "default_markers")]
    pub markers: String,
    /// Smoothing and loss timeouts.
    #[serde(default)]
    pub tracking: Option<TrackSettings>,
    /// `probe_T_tool` (default: at the tip, tool z from the marker towards the tip).
    #[serde(default)]
    pub probe_tool: Option<PoseSpec>,
}

/// A scene, loaded and checked, with its files read.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The file as written.
    pub file: SceneFile,
    /// The scene file's folder.
    pub dir: PathBuf,
    /// The robot library: built-ins plus the scene's files.
    pub robots: Vec<RobotModel>,
    /// The robot standing at the base.
    pub robot: RobotModel,
    /// Starting joints.
    pub start: Joints,
    /// The marker map.
    pub map: MarkerMap,
    /// Tracking settings.
    pub tracking: TrackSettings,
    /// `probe_T_tool`, if the scene sets it.
    pub probe_tool: Option<Pose>,
}

/// A scene that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SceneError(pub String);

fn load_robot(name: &str, dir: &Path) -> Result<RobotModel, String> {
    let local = dir.join(name);
    if rpar_core::robot::builtin_source(name).is_none() && local.is_file() {
        return RobotModel::from_file(&local).map_err(|e| e.to_string());
    }
    RobotModel::load(name).map_err(|e| e.to_string())
}

impl Scene {
    /// Parses scene text; `path` names the file in errors and anchors relative paths.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, SceneError> {
        let opts = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let file: SceneFile = opts.from_str(text).map_err(|e| {
            SceneError(format!(
                "{}:{}:{}: {} (expected a scene: (version: 1, robot: (name: \"irb120\"), camera: Synthetic((eye: …, target: …)), …), see scenes/default.ron)",
                path.display(),
                e.span.start.line,
                e.span.start.col,
                e.code
            ))
        })?;
        let bad = |m: String| SceneError(format!("{}: {m}", path.display()));
        if file.version != SCENE_VERSION {
            return Err(bad(format!(
                "version {}: this rpar reads version {SCENE_VERSION}",
                file.version
            )));
        }
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        let mut robots = rpar_core::robot::builtins().map_err(|e| bad(e.to_string()))?;
        for f in &file.robot_files {
            let r = load_robot(f, &dir).map_err(|e| bad(format!("robot_files: {e}")))?;
            robots.retain(|x| x.name != r.name);
            robots.push(r);
        }
        let mut robot = match robots.iter().find(|r| r.name == file.robot.name) {
            Some(r) => r.clone(),
            None => {
                let r =
                    load_robot(&file.robot.name, &dir).map_err(|e| bad(format!("robot: {e}")))?;
                robots.push(r.clone());
                r
            }
        };
        if let Some(m) = &file.robot.mount {
            robot.mount = m.pose();
        }
        let start = match &file.robot.start_deg {
            Some(d) => {
                if d.len() != 6 {
                    return Err(bad(format!(
                        "robot.start_deg: {} values, expected 6 joint angles in degrees",
                        d.len()
                    )));
                }
                let q = Joints::from_iterator(d.iter().map(|v| v.to_radians()));
                if !robot.within_limits(&q, 1e-9) {
                    return Err(bad(format!(
                        "robot.start_deg: {:?} is outside the limits of {}",
                        d, robot.name
                    )));
                }
                q
            }
            None => robot.home,
        };
        let map =
            MarkerMap::load(&dir.join(&file.markers)).map_err(|e| bad(format!("markers: {e}")))?;
        if let CameraConfig::Synthetic(b) = &file.camera {
            b.scene(&map).map_err(bad)?;
        }
        Ok(Self {
            tracking: file.tracking.unwrap_or_default(),
            probe_tool: file.probe_tool.map(|p| p.pose()),
            dir,
            robots,
            robot,
            start,
            map,
            file,
        })
    }

    /// Loads a scene file.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError(format!("{}: cannot read the scene: {e}", path.display())))?;
        Self::from_str(&text, path)
    }
}
