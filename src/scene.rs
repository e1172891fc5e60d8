//! Scene files (`scenes/*.ron`): the robot and its placement, the camera source, the marker map,
//! tracking settings and the probe tool. Versioned; relative paths are relative to the scene
//! file. Errors name the file, line, column and what was expected.

use std::path::{Path, PathBuf};

use rpar_camera::{CameraConfig, PoseSpec};
use rpar_core::cfv::{Cfv, Margins};
use rpar_core::ik::IkBranch;
use rpar_core::plan::TaskSettings;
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
    /// The Collision-Free Volume: sphere files and scripted paint strokes.
    #[serde(default)]
    pub cfv: Option<CfvSpec>,
    /// Class I tasks.
    #[serde(default)]
    pub tasks: Vec<TaskSpec>,
    /// What a scripted run must find.
    #[serde(default)]
    pub expect: Vec<Expectation>,
}

/// The largest physical probe sphere a stroke may use (m).
pub const MAX_PROBE_RADIUS: f64 = 0.5;

/// The most probe samples one scripted stroke may have.
pub const MAX_STROKE_SAMPLES: usize = 200_000;

/// One scripted paint stroke: probe-tip samples with the physical sphere radius r.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum StrokeSpec {
    /// Samples given point by point (m, base frame).
    Points {
        /// Physical radius r (m).
        radius: f64,
        /// The samples.
        points: Vec<[f64; 3]>,
    },
    /// Samples every `step` along a straight line.
    Line {
        /// Start (m).
        from: [f64; 3],
        /// End (m).
        to: [f64; 3],
        /// Spacing (m).
        step: f64,
        /// Physical radius r (m).
        radius: f64,
    },
    /// Samples on a grid of spacing `step` filling a box (a user sweeping a region).
    Box {
        /// Lower corner (m).
        min: [f64; 3],
        /// Upper corner (m).
        max: [f64; 3],
        /// Spacing (m).
        step: f64,
        /// Physical radius r (m).
        radius: f64,
    },
}

impl StrokeSpec {
    /// The samples and the physical radius.
    pub fn samples(&self) -> Result<(Vec<nalgebra::Vector3<f64>>, f64), String> {
        use nalgebra::Vector3;
        let ok = |v: f64| v.is_finite() && v > 0.0;
        let r = match self {
            Self::Points { radius, .. } | Self::Line { radius, .. } | Self::Box { radius, .. } => {
                *radius
            }
        };
        if !(ok(r) && r <= MAX_PROBE_RADIUS) {
            return Err(format!(
                "radius {r}: expected the probe sphere's radius, more than 0 and at most {MAX_PROBE_RADIUS} m"
            ));
        }
        match self {
            Self::Points { radius, points } => {
                Ok((points.iter().map(|p| Vector3::from(*p)).collect(), *radius))
            }
            Self::Line {
                from,
                to,
                step,
                radius,
            } => {
                if !ok(*step) {
                    return Err("step must be positive".into());
                }
                let (a, b) = (Vector3::from(*from), Vector3::from(*to));
                let n = ((b - a).norm() / step).ceil().max(1.0);
                if n.is_nan() || n > MAX_STROKE_SAMPLES as f64 {
                    return Err(format!(
                        "more than {MAX_STROKE_SAMPLES} samples; use a larger step"
                    ));
                }
                let n = n as usize;
                Ok((
                    (0..=n)
                        .map(|i| a + (b - a) * (i as f64 / n as f64))
                        .collect(),
                    *radius,
                ))
            }
            Self::Box {
                min,
                max,
                step,
                radius,
            } => {
                if !ok(*step) || (0..3).any(|i| max[i] < min[i]) {
                    return Err("step must be positive and max ≥ min".into());
                }
                let count_f = |i: usize| ((max[i] - min[i]) / step).round() + 1.0;
                let total = count_f(0) * count_f(1) * count_f(2);
                if total.is_nan() || total > MAX_STROKE_SAMPLES as f64 {
                    return Err(format!(
                        "more than {MAX_STROKE_SAMPLES} samples; use a larger step"
                    ));
                }
                let count = |i: usize| count_f(i) as usize;
                let mut v = Vec::new();
                for i in 0..count(0) {
                    for j in 0..count(1) {
                        for k in 0..count(2) {
                            v.push(Vector3::new(
                                min[0] + i as f64 * step,
                                min[1] + j as f64 * step,
                                min[2] + k as f64 * step,
                            ));
                        }
                    }
                }
                Ok((v, *radius))
            }
        }
    }
}

/// The CFV of a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CfvSpec {
    /// Sphere files (`rpar cfv` JSON or RON), merged.
    #[serde(default)]
    pub files: Vec<String>,
    /// Paint strokes, painted in order.
    #[serde(default)]
    pub strokes: Vec<StrokeSpec>,
    /// The margins of eq. (3) (default 2, 5 and 5 mm).
    #[serde(default)]
    pub margins: Option<Margins>,
}

/// A configuration of a task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ConfigSpec {
    /// Joint angles (degrees).
    Joints(Vec<f64>),
    /// A tool pose in the base frame solved by IK: the branch if given, else the solution nearest
    /// the previous configuration (or the start joints).
    Pose {
        /// Position (m).
        xyz: [f64; 3],
        /// Roll, pitch, yaw (degrees).
        rpy_deg: [f64; 3],
        /// Which closed-form branch.
        #[serde(default)]
        branch: Option<IkBranch>,
    },
}

/// A Class I task: start, intermediate configurations and goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Name (output files are named after it).
    pub name: String,
    /// Start, intermediates, goal.
    pub configurations: Vec<ConfigSpec>,
    /// Planner and post-processing.
    #[serde(default)]
    pub settings: TaskSettings,
}

/// A check a scripted run makes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Expectation {
    /// The task's path is found.
    PathFound(String),
    /// The task has no path (the planner must say so).
    NoPath(String),
    /// The task's timed path lasts at most this long (s).
    MaxDuration(String, f64),
    /// The task's gravity effort is at most this (J).
    MaxEffort(String, f64),
    /// The CFV has at least this many spheres.
    MinSpheres(usize),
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
    /// The CFV, loaded and painted.
    pub cfv: Cfv,
    /// Each task's configurations, resolved to joints (rad).
    pub tasks: Vec<(TaskSpec, Vec<Joints>)>,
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

/// Loads the sphere files and paints the strokes.
fn build_cfv(spec: &CfvSpec, dir: &Path) -> Result<Cfv, String> {
    let mut spheres = Vec::new();
    for f in &spec.files {
        let c = Cfv::load(&dir.join(f)).map_err(|e| format!("cfv.files: {e}"))?;
        spheres.extend_from_slice(c.spheres());
    }
    let mut cfv = Cfv::from_spheres(spheres);
    let margins = spec.margins.unwrap_or_default();
    for (i, s) in spec.strokes.iter().enumerate() {
        let (samples, r) = s.samples().map_err(|e| format!("cfv.strokes[{i}]: {e}"))?;
        cfv.paint_stroke(&samples, r, &margins).ok_or_else(|| {
            format!(
                "cfv.strokes[{i}]: radius {r} m leaves nothing after the margins of eq. (3) ({} m)",
                margins.total()
            )
        })?;
    }
    Ok(cfv)
}

/// A configuration as joints.
fn resolve(robot: &RobotModel, c: &ConfigSpec, seed: &Joints) -> Result<Joints, String> {
    match c {
        ConfigSpec::Joints(d) => {
            if d.len() != 6 {
                return Err(format!(
                    "{} values, expected 6 joint angles in degrees",
                    d.len()
                ));
            }
            let q = Joints::from_iterator(d.iter().map(|v| v.to_radians()));
            if !robot.within_limits(&q, 1e-9) {
                return Err(format!("{d:?} is outside the limits of {}", robot.name));
            }
            Ok(q)
        }
        ConfigSpec::Pose {
            xyz,
            rpy_deg,
            branch,
        } => {
            let target = PoseSpec {
                xyz: *xyz,
                rpy_deg: *rpy_deg,
            }
            .pose();
            let sols = robot.ik(&target, seed).map_err(|e| e.to_string())?;
            let pick = match branch {
                Some(b) => sols.into_iter().find(|s| s.branch == *b).ok_or_else(|| {
                    format!("pose reachable, but not on the {b:?} branch inside the limits")
                })?,
                None => sols
                    .into_iter()
                    .next()
                    .ok_or_else(|| "no IK solution".to_string())?,
            };
            Ok(pick.q)
        }
    }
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
        let cfv = match &file.cfv {
            Some(spec) => build_cfv(spec, &dir).map_err(bad)?,
            None => Cfv::new(),
        };
        let mut tasks = Vec::new();
        let mut names = std::collections::BTreeSet::new();
        for (i, t) in file.tasks.iter().enumerate() {
            if !names.insert(t.name.clone()) {
                return Err(bad(format!(
                    "tasks[{i}]: the name '{}' is used twice",
                    t.name
                )));
            }
            if t.configurations.len() < 2 {
                return Err(bad(format!(
                    "tasks[{i}] ({}): expected a start and a goal configuration at least",
                    t.name
                )));
            }
            t.settings
                .check()
                .map_err(|e| bad(format!("tasks[{i}] ({}).settings: {e}", t.name)))?;
            let mut qs: Vec<Joints> = Vec::new();
            for (j, c) in t.configurations.iter().enumerate() {
                let seed = qs.last().copied().unwrap_or(start);
                let q = resolve(&robot, c, &seed).map_err(|e| {
                    bad(format!("tasks[{i}] ({}).configurations[{j}]: {e}", t.name))
                })?;
                qs.push(q);
            }
            tasks.push((t.clone(), qs));
        }
        for (i, e) in file.expect.iter().enumerate() {
            let name = match e {
                Expectation::PathFound(n)
                | Expectation::NoPath(n)
                | Expectation::MaxDuration(n, _)
                | Expectation::MaxEffort(n, _) => Some(n),
                Expectation::MinSpheres(_) => None,
            };
            if let Some(n) = name
                && !names.contains(n)
            {
                return Err(bad(format!("expect[{i}]: no task named '{n}'")));
            }
        }
        Ok(Self {
            tracking: file.tracking.unwrap_or_default(),
            probe_tool: file.probe_tool.map(|p| p.pose()),
            dir,
            robots,
            robot,
            start,
            map,
            cfv,
            tasks,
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
