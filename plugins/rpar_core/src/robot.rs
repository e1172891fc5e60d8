//! Robot models: the serial-chain description (standard DH, limits, inertial data, tool and
//! end-effector bounding cylinder), the RON file format of `assets/robots/`, and the built-ins.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::pose::{self, Pose};

/// Number of joints of every rpar robot (6R arms with a spherical wrist).
pub const DOF: usize = 6;

/// A joint configuration in radians, `q1..q6`.
pub type Joints = SVector<f64, DOF>;

/// Errors from loading or checking a robot description.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The named robot is neither a built-in nor a readable file.
    #[error("unknown robot '{name}': not a built-in ({known}) and no such file")]
    Unknown {
        /// What the user asked for.
        name: String,
        /// The built-in names, comma separated.
        known: String,
    },
    /// The file could not be read.
    #[error("{path}: cannot read robot file: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid RON for a robot description.
    #[error(transparent)]
    Syntax(#[from] crate::io::RonError),
    /// The file parses but describes an impossible robot.
    #[error("{path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The offending field, such as `joints[2].limits_deg`.
        field: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// Standard Denavit–Hartenberg parameters of one revolute joint:
/// `A_i = Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)` with `θ_i = q_i + offset_i`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dh {
    /// Link offset along the previous z axis (m).
    pub d: f64,
    /// Link length along the new x axis (m).
    pub a: f64,
    /// Link twist about the new x axis (rad).
    pub alpha: f64,
    /// Joint angle offset added to `q` (rad).
    pub offset: f64,
}

/// One link of the chain: its joint, limits and inertial data.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// The DH parameters of the joint that moves this link.
    pub dh: Dh,
    /// Joint position limits `(min, max)` in rad.
    pub limits: (f64, f64),
    /// Maximum joint speed (rad/s).
    pub vmax: f64,
    /// Maximum joint acceleration (rad/s²).
    pub amax: f64,
    /// Link mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame `i` (m).
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass in the link frame, kg·m².
    pub inertia: Matrix3<f64>,
}

/// The end-effector's bounding cylinder: axis along z of `tool_T_cylinder`, from `z = 0` to
/// `z = length`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundingCylinder {
    /// Radius (m).
    pub radius: f64,
    /// Length along the axis (m).
    pub length: f64,
    /// Placement of the cylinder's base frame in the tool frame.
    pub tool_t_cylinder: Pose,
}

/// A complete robot description.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    /// Short identifier, such as `puma560`.
    pub name: String,
    /// Human-readable name.
    pub title: String,
    /// Maker.
    pub manufacturer: String,
    /// Where the numbers come from.
    pub source: String,
    /// Gravity in the world frame (m/s²).
    pub gravity: Vector3<f64>,
    /// Placement of the robot's base frame 0 in the world frame (marker B): `world_T_base`.
    pub mount: Pose,
    /// The six links.
    pub links: [Link; DOF],
    /// `flange_T_tool`: the tool frame in the last link frame.
    pub tool: Pose,
    /// The end-effector bounding cylinder, in the tool frame.
    pub end_effector: BoundingCylinder,
    /// A comfortable start configuration (rad).
    pub home: Joints,
    /// Parts besides the end-effector cylinder that must stay inside the CFV (the paper: the
    /// choice of critical parts depends on the application).
    pub critical_parts: Vec<CriticalPart>,
}

/// Which frame a critical part is attached to.
pub const TOOL_FRAME: usize = DOF + 1;

/// A solid attached to a frame of the robot that the validity check keeps inside the CFV.
#[derive(Clone, Debug, PartialEq)]
pub struct CriticalPart {
    /// Name shown in failure reasons, such as `wrist`.
    pub name: String,
    /// Frame index: `0..=6` for the DH frames (`i` moves with joint `i`), [`TOOL_FRAME`] for the
    /// tool frame.
    pub frame: usize,
    /// The solid, in its own frame.
    pub shape: crate::cfv::Shape,
    /// `frame_T_shape`.
    pub offset: Pose,
}

impl RobotModel {
    /// The end-effector bounding cylinder as a critical part on the tool frame.
    pub fn end_effector_part(&self) -> CriticalPart {
        CriticalPart {
            name: "end_effector".into(),
            frame: TOOL_FRAME,
            shape: crate::cfv::Shape::Cylinder {
                radius: self.end_effector.radius,
                length: self.end_effector.length,
            },
            offset: self.end_effector.tool_t_cylinder,
        }
    }

    /// The end-effector cylinder followed by the declared critical parts.
    pub fn all_critical_parts(&self) -> Vec<CriticalPart> {
        let mut v = vec![self.end_effector_part()];
        v.extend(self.critical_parts.iter().cloned());
        v
    }
}

impl RobotModel {
    /// Joint limits as two vectors `(min, max)`.
    pub fn limits(&self) -> (Joints, Joints) {
        (
            Joints::from_fn(|i, _| self.links[i].limits.0),
            Joints::from_fn(|i, _| self.links[i].limits.1),
        )
    }

    /// Whether `q` is inside the joint limits (with `tol` rad slack).
    pub fn within_limits(&self, q: &Joints, tol: f64) -> bool {
        self.links
            .iter()
            .zip(q.iter())
            .all(|(l, &v)| v >= l.limits.0 - tol && v <= l.limits.1 + tol)
    }

    /// The joints that are outside their limits, with the amount by which they are (rad).
    pub fn limit_violations(&self, q: &Joints) -> Vec<(usize, f64)> {
        self.links
            .iter()
            .zip(q.iter())
            .enumerate()
            .filter_map(|(i, (l, &v))| {
                if v < l.limits.0 {
                    Some((i, l.limits.0 - v))
                } else if v > l.limits.1 {
                    Some((i, v - l.limits.1))
                } else {
                    None
                }
            })
            .collect()
    }

    /// Maximum joint speeds (rad/s).
    pub fn vmax(&self) -> Joints {
        Joints::from_fn(|i, _| self.links[i].vmax)
    }

    /// Maximum joint accelerations (rad/s²).
    pub fn amax(&self) -> Joints {
        Joints::from_fn(|i, _| self.links[i].amax)
    }

    /// An upper bound on the distance the chain reaches from the first joint axis, used to
    /// report how far out of reach a pose is.
    pub fn reach(&self) -> f64 {
        self.links
            .iter()
            .map(|l| l.dh.a.abs() + l.dh.d.abs())
            .sum::<f64>()
            + self.tool.translation.vector.norm()
    }

    /// Parses a robot description from RON text; `path` names the source in errors.
    pub fn from_ron_str(text: &str, path: &Path) -> Result<Self, RobotError> {
        let file: RobotFile = crate::io::from_ron(
            text,
            path,
            "a robot description, see assets/robots/puma560.ron",
        )?;
        file.into_model(path)
    }

    /// Loads a robot description from a RON file.
    pub fn from_file(path: &Path) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_ron_str(&text, path)
    }

    /// A built-in robot by name, or a robot file by path.
    pub fn load(name_or_path: &str) -> Result<Self, RobotError> {
        if let Some(text) = builtin_source(name_or_path) {
            let path = PathBuf::from(format!("assets/robots/{name_or_path}.ron"));
            return Self::from_ron_str(text, &path);
        }
        let path = Path::new(name_or_path);
        if path.is_file() {
            return Self::from_file(path);
        }
        Err(RobotError::Unknown {
            name: name_or_path.to_string(),
            known: BUILTINS
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// The description as RON text in the file format (degrees for angles).
    pub fn to_ron_string(&self) -> Result<String, ron::Error> {
        ron::ser::to_string_pretty(
            &RobotFile::from_model(self),
            ron::ser::PrettyConfig::default(),
        )
    }
}

/// The built-in robots: name and the RON text of their file in `assets/robots/`.
pub const BUILTINS: &[(&str, &str)] = &[
    (
        "puma560",
        include_str!("../../../assets/robots/puma560.ron"),
    ),
    ("irb120", include_str!("../../../assets/robots/irb120.ron")),
    (
        "kr6r900",
        include_str!("../../../assets/robots/kr6r900.ron"),
    ),
];

/// The RON text of a built-in robot.
pub fn builtin_source(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The built-in robots, parsed.
pub fn builtins() -> Result<Vec<RobotModel>, RobotError> {
    BUILTINS.iter().map(|(n, _)| RobotModel::load(n)).collect()
}

// ---------------------------------------------------------------------------------------------
// File format. Angles are in degrees in files (as makers publish them), radians everywhere else.

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    #[serde(default)]
    title: String,
    #[serde(default)]
    manufacturer: String,
    #[serde(default)]
    source: String,
    #[serde(default = "default_gravity")]
    gravity: [f64; 3],
    #[serde(default)]
    mount: PoseFile,
    joints: Vec<JointFile>,
    #[serde(default)]
    tool: PoseFile,
    end_effector: CylinderFile,
    #[serde(default)]
    home_deg: Vec<f64>,
    #[serde(default)]
    critical: Vec<CriticalFile>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CriticalFile {
    name: String,
    /// 0..=6 for DH frames, 7 for the tool frame.
    frame: usize,
    shape: crate::cfv::Shape,
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy_deg: [f64; 3],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    d: f64,
    a: f64,
    alpha_deg: f64,
    #[serde(default)]
    offset_deg: f64,
    limits_deg: (f64, f64),
    vmax_deg_s: f64,
    amax_deg_s2: f64,
    #[serde(default)]
    mass: f64,
    #[serde(default)]
    com: [f64; 3],
    /// `[Ixx, Iyy, Izz, Ixy, Iyz, Ixz]` about the centre of mass, link frame (the Robotics
    /// Toolbox order).
    #[serde(default)]
    inertia: [f64; 6],
}

#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy_deg: [f64; 3],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CylinderFile {
    radius: f64,
    length: f64,
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy_deg: [f64; 3],
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

impl PoseFile {
    fn to_pose(&self) -> Pose {
        pose::from_xyz_rpy(self.xyz, self.rpy_deg.map(f64::to_radians))
    }

    fn from_pose(p: &Pose) -> Self {
        let (r, pi, y) = p.rotation.euler_angles();
        let t = p.translation.vector;
        Self {
            xyz: [t.x, t.y, t.z],
            rpy_deg: [r.to_degrees(), pi.to_degrees(), y.to_degrees()],
        }
    }
}

impl RobotFile {
    fn into_model(self, path: &Path) -> Result<RobotModel, RobotError> {
        let invalid = |field: String, message: String| RobotError::Invalid {
            path: path.to_path_buf(),
            field,
            message,
        };
        if self.name.trim().is_empty() {
            return Err(invalid("name".into(), "must not be empty".into()));
        }
        if self.joints.len() != DOF {
            return Err(invalid(
                "joints".into(),
                format!(
                    "expected {DOF} revolute joints, found {}",
                    self.joints.len()
                ),
            ));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let mut links = Vec::with_capacity(DOF);
        for (i, j) in self.joints.iter().enumerate() {
            let field = |f: &str| format!("joints[{i}].{f}");
            let all = [
                j.d,
                j.a,
                j.alpha_deg,
                j.offset_deg,
                j.limits_deg.0,
                j.limits_deg.1,
                j.vmax_deg_s,
                j.amax_deg_s2,
                j.mass,
            ];
            if !finite(&all) || !finite(&j.com) || !finite(&j.inertia) {
                return Err(invalid(
                    format!("joints[{i}]"),
                    "every number must be finite".into(),
                ));
            }
            if j.limits_deg.0 >= j.limits_deg.1 {
                return Err(invalid(
                    field("limits_deg"),
                    format!(
                        "expected (min, max) with min < max, found {:?}",
                        j.limits_deg
                    ),
                ));
            }
            if j.vmax_deg_s <= 0.0 {
                return Err(invalid(
                    field("vmax_deg_s"),
                    "expected a positive speed".into(),
                ));
            }
            if j.amax_deg_s2 <= 0.0 {
                return Err(invalid(
                    field("amax_deg_s2"),
                    "expected a positive acceleration".into(),
                ));
            }
            if j.mass < 0.0 {
                return Err(invalid(field("mass"), "expected a mass ≥ 0 kg".into()));
            }
            let [ixx, iyy, izz, ixy, iyz, ixz] = j.inertia;
            let inertia = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
            let eig = inertia.symmetric_eigenvalues();
            if eig.iter().any(|&e| e < -1e-12) {
                return Err(invalid(
                    field("inertia"),
                    "expected a positive semi-definite inertia [Ixx, Iyy, Izz, Ixy, Iyz, Ixz]"
                        .into(),
                ));
            }
            links.push(Link {
                dh: Dh {
                    d: j.d,
                    a: j.a,
                    alpha: j.alpha_deg.to_radians(),
                    offset: j.offset_deg.to_radians(),
                },
                limits: (j.limits_deg.0.to_radians(), j.limits_deg.1.to_radians()),
                vmax: j.vmax_deg_s.to_radians(),
                amax: j.amax_deg_s2.to_radians(),
                mass: j.mass,
                com: Vector3::from(j.com),
                inertia,
            });
        }
        let ee = &self.end_effector;
        if !(ee.radius > 0.0 && ee.length > 0.0 && ee.radius.is_finite() && ee.length.is_finite()) {
            return Err(invalid(
                "end_effector".into(),
                "expected a radius and a length > 0 m".into(),
            ));
        }
        if !finite(&self.gravity) {
            return Err(invalid(
                "gravity".into(),
                "every number must be finite".into(),
            ));
        }
        let h = &self.home_deg;
        let home = match h.len() {
            0 => Joints::zeros(),
            DOF if finite(h) => Joints::from_fn(|i, _| h[i].to_radians()),
            _ => {
                return Err(invalid(
                    "home_deg".into(),
                    format!("expected {DOF} finite angles, found {}", h.len()),
                ));
            }
        };
        let mut critical_parts = Vec::with_capacity(self.critical.len());
        for (i, c) in self.critical.iter().enumerate() {
            if c.frame > TOOL_FRAME {
                return Err(invalid(
                    format!("critical[{i}].frame"),
                    format!(
                        "expected 0..=6 for a DH frame or {TOOL_FRAME} for the tool, found {}",
                        c.frame
                    ),
                ));
            }
            if !c.shape.is_valid() || !finite(&c.xyz) || !finite(&c.rpy_deg) {
                return Err(invalid(
                    format!("critical[{i}].shape"),
                    "expected positive, finite dimensions".into(),
                ));
            }
            critical_parts.push(CriticalPart {
                name: c.name.clone(),
                frame: c.frame,
                shape: c.shape,
                offset: pose::from_xyz_rpy(c.xyz, c.rpy_deg.map(f64::to_radians)),
            });
        }
        let links: [Link; DOF] = links
            .try_into()
            .map_err(|_| invalid("joints".into(), format!("expected {DOF} joints")))?;
        let model = RobotModel {
            name: self.name,
            title: self.title,
            manufacturer: self.manufacturer,
            source: self.source,
            gravity: Vector3::from(self.gravity),
            mount: self.mount.to_pose(),
            links,
            tool: self.tool.to_pose(),
            end_effector: BoundingCylinder {
                radius: ee.radius,
                length: ee.length,
                tool_t_cylinder: pose::from_xyz_rpy(ee.xyz, ee.rpy_deg.map(f64::to_radians)),
            },
            home,
            critical_parts,
        };
        crate::ik::check_ik_structure(&model)
            .map_err(|e| invalid("joints".into(), e.to_string()))?;
        if !model.within_limits(&model.home, 1e-9) {
            return Err(invalid(
                "home_deg".into(),
                "the home configuration is outside the joint limits".into(),
            ));
        }
        Ok(model)
    }

    fn from_model(m: &RobotModel) -> Self {
        let cyl = PoseFile::from_pose(&m.end_effector.tool_t_cylinder);
        RobotFile {
            name: m.name.clone(),
            title: m.title.clone(),
            manufacturer: m.manufacturer.clone(),
            source: m.source.clone(),
            gravity: m.gravity.into(),
            mount: PoseFile::from_pose(&m.mount),
            joints: m
                .links
                .iter()
                .map(|l| JointFile {
                    d: l.dh.d,
                    a: l.dh.a,
                    alpha_deg: l.dh.alpha.to_degrees(),
                    offset_deg: l.dh.offset.to_degrees(),
                    limits_deg: (l.limits.0.to_degrees(), l.limits.1.to_degrees()),
                    vmax_deg_s: l.vmax.to_degrees(),
                    amax_deg_s2: l.amax.to_degrees(),
                    mass: l.mass,
                    com: l.com.into(),
                    inertia: [
                        l.inertia[(0, 0)],
                        l.inertia[(1, 1)],
                        l.inertia[(2, 2)],
                        l.inertia[(0, 1)],
                        l.inertia[(1, 2)],
                        l.inertia[(0, 2)],
                    ],
                })
                .collect(),
            tool: PoseFile::from_pose(&m.tool),
            end_effector: CylinderFile {
                radius: m.end_effector.radius,
                length: m.end_effector.length,
                xyz: cyl.xyz,
                rpy_deg: cyl.rpy_deg,
            },
            home_deg: m.home.iter().map(|v| v.to_degrees()).collect(),
            critical: m
                .critical_parts
                .iter()
                .map(|c| {
                    let p = PoseFile::from_pose(&c.offset);
                    CriticalFile {
                        name: c.name.clone(),
                        frame: c.frame,
                        shape: c.shape,
                        xyz: p.xyz,
                        rpy_deg: p.rpy_deg,
                    }
                })
                .collect(),
        }
    }
}
