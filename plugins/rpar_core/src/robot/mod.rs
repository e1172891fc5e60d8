//! Robot models: one serial-chain description for every arm (URDF-style joint origins and axes,
//! limits, inertial data, tool and end-effector bounding cylinder), loaded from the DH RON files
//! of `assets/robots/`, from URDF files, or from a RON file that wraps a URDF; and the built-ins.
//!
//! Frames: index 0 is the robot's base (the mount, in the world frame of marker B); index
//! `i = 1..=n` is the link moved by movable joint `i`, with its origin on that joint's axis; the
//! flange (the tip link) is fixed to link `n`; the tool frame is fixed to the flange.

pub mod collision;
mod dh_file;
pub mod urdf;

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use crate::pose::Pose;

pub use crate::joints::{Joints, MAX_DOF, MIN_DOF};
pub use dh_file::{BUILTINS, builtin_names, builtin_source, builtins};

/// Whether `name` is a built-in robot.
pub fn is_builtin(name: &str) -> bool {
    builtin_names().contains(&name)
}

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
    /// A URDF file that cannot be used.
    #[error(transparent)]
    Urdf(Box<urdf::UrdfError>),
}

impl From<urdf::UrdfError> for RobotError {
    fn from(e: urdf::UrdfError) -> Self {
        RobotError::Urdf(Box::new(e))
    }
}

/// Standard Denavit–Hartenberg parameters of one revolute joint:
/// `A_i = Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)` with `θ_i = sign_i·q_i + offset_i`.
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
    /// `+1` when the joint turns positively about the DH z axis, `−1` when against it.
    pub sign: f64,
}

impl Dh {
    /// `θ` of this joint at `q`.
    pub fn theta(&self, q: f64) -> f64 {
        self.sign * q + self.offset
    }

    /// `q` of this joint at `θ`.
    pub fn q(&self, theta: f64) -> f64 {
        self.sign * (theta - self.offset)
    }

    /// `Tx(a)·Rx(α)`: the part of the DH transform after the joint's rotation.
    pub fn after_joint(&self) -> Pose {
        Pose::from_parts(
            nalgebra::Translation3::new(self.a, 0.0, 0.0),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.alpha),
        )
    }

    /// `Tz(d)·Rz(offset)`: the part before it.
    pub fn before_joint(&self) -> Pose {
        Pose::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, self.d),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.offset),
        )
    }
}

/// A six-joint chain in DH form: `base_T_flange(q) = base_t_0 · A_1(q_1)···A_6(q_6) ·
/// t6_t_flange`. The closed-form solvers work on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhChain {
    /// The DH base frame 0 in the robot's base frame.
    pub base_t_0: Pose,
    /// The six joints.
    pub dh: [Dh; 6],
    /// The flange in DH frame 6.
    pub t6_t_flange: Pose,
    /// Whether the chain is the robot exactly (a DH file), or extracted from joint axes with
    /// tolerances (a URDF), so that closed-form solutions need a polish on the true chain.
    pub exact: bool,
}

/// How a movable joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Turns about its axis (URDF `revolute` and `continuous`).
    Revolute,
    /// Slides along its axis (URDF `prismatic`).
    Prismatic,
}

/// One movable joint and the link it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// The joint's name (URDF joint name, or `joint_i` for DH robots).
    pub joint: String,
    /// The moved link's name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The joint frame in the previous link frame (`0` = the base) at `q = 0`; fixed joints
    /// between movable ones are folded in.
    pub origin: Pose,
    /// `origin` as a rotation matrix and a translation, for the chain's products.
    pub(crate) origin_frame: crate::kinematics::LinkFrame,
    /// How `axis` is multiplied.
    pub(crate) axis_kind: crate::kinematics::AxisKind,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Joint position limits `(min, max)` in rad (m for prismatic joints).
    pub limits: (f64, f64),
    /// Maximum joint speed (rad/s or m/s).
    pub vmax: f64,
    /// Maximum joint acceleration (rad/s² or m/s²).
    pub amax: f64,
    /// Largest torque (N·m; N for a prismatic joint) the joint may exert, when the robot's data
    /// gives one (a URDF `<limit effort>`, a DH file's `effort_nm`).
    pub effort: Option<f64>,
    /// Mass of the link and of every link fixed to it (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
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

/// Which inverse-kinematics solver a robot gets, chosen by classifying its joint axes.
#[derive(Clone, Debug, PartialEq)]
pub enum Solver {
    /// Six revolute joints with a spherical wrist (OPW type: PUMA, ABB, KUKA, Fanuc, Stäubli):
    /// closed form, up to 8 branches.
    SphericalWrist(DhChain),
    /// Six revolute joints with axes 2, 3 and 4 parallel (UR type): closed form, up to 8
    /// branches.
    ThreeParallel(DhChain),
    /// Any other six-joint arm: damped least squares from branch-diverse seeds.
    Numerical,
    /// Seven joints: damped least squares across the redundancy, by sweeping one joint.
    Redundant {
        /// The swept joint (0-based).
        swept: usize,
    },
}

impl Solver {
    /// A short name for listings.
    pub fn label(&self) -> &'static str {
        match self {
            Solver::SphericalWrist(_) => "spherical-wrist closed form (8 branches)",
            Solver::ThreeParallel(_) => "three-parallel-axes closed form (8 branches)",
            Solver::Numerical => "numerical (damped least squares, multi-start)",
            Solver::Redundant { .. } => "redundant 7-joint (swept joint, damped least squares)",
        }
    }

    /// The DH chain of the closed-form solvers.
    pub fn dh(&self) -> Option<&DhChain> {
        match self {
            Solver::SphericalWrist(c) | Solver::ThreeParallel(c) => Some(c),
            _ => None,
        }
    }
}

/// A visual of a link: a mesh file or a primitive, placed in a chain frame, with a colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Visual {
    /// The frame it is fixed to: `0` base, `1..=n` links, `n + 1` the flange, or an off-chain
    /// link (see [`RobotModel::off_chain`]) by `n + 2 + k`.
    pub frame: usize,
    /// `frame_T_visual`.
    pub origin: Pose,
    /// What to draw.
    pub geometry: Geometry,
    /// RGBA colour in 0..1, when the description gives one.
    pub rgba: Option<[f32; 4]>,
}

/// A URDF geometry.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// A box of full sizes (m).
    Box([f64; 3]),
    /// A cylinder about z, centred.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// A sphere.
    Sphere(f64),
    /// A mesh file, resolved to a path, with its scale. `None` when the file was not found
    /// (it is then drawn as a primitive).
    Mesh {
        /// The file, when found.
        path: Option<PathBuf>,
        /// The URI as written.
        uri: String,
        /// Scale per axis.
        scale: [f64; 3],
    },
}

/// A link off the base→tip chain (a gripper finger, a fixed leaf): drawn at its zero position.
#[derive(Clone, Debug, PartialEq)]
pub struct OffChain {
    /// The link's name.
    pub name: String,
    /// The chain frame it hangs from (as [`Visual::frame`]).
    pub parent: usize,
    /// `parent_T_link` at zero joint positions.
    pub origin: Pose,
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
    /// The movable joints and their links, base to tip (6 or 7).
    pub links: Vec<Link>,
    /// `link_n_T_flange`: the tip link in the last moved link's frame.
    pub flange: Pose,
    /// `flange` as a [`crate::kinematics::LinkFrame`], and the pose it was made from.
    pub(crate) flange_cache: (crate::kinematics::LinkFrame, Pose),
    /// The tip link's name.
    pub tip: String,
    /// `flange_T_tool`: the tool frame in the flange frame.
    pub tool: Pose,
    /// The end-effector bounding cylinder, in the tool frame.
    pub end_effector: BoundingCylinder,
    /// A comfortable start configuration.
    pub home: Joints,
    /// Parts besides the end-effector cylinder that must stay inside the CFV (the paper: the
    /// choice of critical parts depends on the application).
    pub critical_parts: Vec<CriticalPart>,
    /// The inverse-kinematics solver this robot's geometry allows.
    pub solver: Solver,
    /// The visual geometry (empty for DH robots, which are drawn from their chain).
    pub visuals: Vec<Visual>,
    /// Links off the chain, for drawing.
    pub off_chain: Vec<OffChain>,
    /// Warnings from loading (missing meshes, missing inertials), for stderr and the window.
    pub warnings: Vec<String>,
}

/// A solid attached to a frame of the robot that the validity check keeps inside the CFV.
#[derive(Clone, Debug, PartialEq)]
pub struct CriticalPart {
    /// Name shown in failure reasons, such as `wrist`.
    pub name: String,
    /// Frame index: `0` the base, `1..=n` the links, [`RobotModel::tool_frame`] the tool.
    pub frame: usize,
    /// The solid, in its own frame.
    pub shape: crate::cfv::Shape,
    /// `frame_T_shape`.
    pub offset: Pose,
}

impl RobotModel {
    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.links.len()
    }

    /// The frame index of the tool frame (`n + 1`), for critical parts.
    pub fn tool_frame(&self) -> usize {
        self.dof() + 1
    }

    /// The end-effector bounding cylinder as a critical part on the tool frame.
    pub fn end_effector_part(&self) -> CriticalPart {
        CriticalPart {
            name: "end_effector".into(),
            frame: self.tool_frame(),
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

    /// `n` zeros.
    pub fn zeros(&self) -> Joints {
        Joints::zeros(self.dof())
    }

    /// Each joint's largest torque (N·m; N for prismatic joints), `None` where the robot's data
    /// gives none.
    pub fn effort_limits(&self) -> Vec<Option<f64>> {
        self.links.iter().map(|l| l.effort).collect()
    }

    /// The largest share of its joint's torque limit that a torque vector takes, and the joint
    /// (0-based), over the joints whose limit is known; `None` when none is.
    pub fn torque_ratio(&self, tau: &[f64]) -> Option<(f64, usize)> {
        self.links
            .iter()
            .zip(tau)
            .enumerate()
            .filter_map(|(i, (l, t))| l.effort.map(|e| (t.abs() / e, i)))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Joint limits as two vectors `(min, max)`.
    pub fn limits(&self) -> (Joints, Joints) {
        (
            Joints::from_fn(self.dof(), |i| self.links[i].limits.0),
            Joints::from_fn(self.dof(), |i| self.links[i].limits.1),
        )
    }

    /// Whether `q` has this robot's length and is inside the joint limits (with `tol` slack).
    pub fn within_limits(&self, q: &Joints, tol: f64) -> bool {
        q.len() == self.dof()
            && self
                .links
                .iter()
                .zip(q.iter())
                .all(|(l, &v)| v >= l.limits.0 - tol && v <= l.limits.1 + tol)
    }

    /// The joints that are outside their limits, with the amount by which they are.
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

    /// Maximum joint speeds.
    pub fn vmax(&self) -> Joints {
        Joints::from_fn(self.dof(), |i| self.links[i].vmax)
    }

    /// Maximum joint accelerations.
    pub fn amax(&self) -> Joints {
        Joints::from_fn(self.dof(), |i| self.links[i].amax)
    }

    /// An upper bound on the distance from the base origin to the tool, used to report how far
    /// out of reach a pose is.
    pub fn reach(&self) -> f64 {
        self.links
            .iter()
            .map(|l| l.origin.translation.vector.norm())
            .sum::<f64>()
            + self.flange.translation.vector.norm()
            + self.tool.translation.vector.norm()
    }

    /// The joint names, base to tip.
    pub fn joint_names(&self) -> Vec<String> {
        self.links.iter().map(|l| l.joint.clone()).collect()
    }

    /// Whether joint `i` turns (revolute).
    pub fn is_revolute(&self, i: usize) -> bool {
        self.links[i].kind == JointKind::Revolute
    }

    /// Whether every movable joint is revolute (the vendor programs need that).
    pub fn all_revolute(&self) -> bool {
        self.links.iter().all(|l| l.kind == JointKind::Revolute)
    }

    /// Parses a robot description from RON text (a DH file or a URDF wrapper); `path` names the
    /// source in errors and anchors relative URDF paths.
    pub fn from_ron_str(text: &str, path: &Path) -> Result<Self, RobotError> {
        if urdf::is_wrapper(text) {
            urdf::from_wrapper_str(text, path, &urdf::PackagePaths::from_env())
        } else {
            dh_file::from_ron_str(text, path)
        }
    }

    /// Loads a robot description from a RON or URDF file.
    pub fn from_file(path: &Path) -> Result<Self, RobotError> {
        Self::from_file_with(path, &urdf::LoadOptions::from_env())
    }

    /// Loads a robot description from a RON or URDF file with explicit URDF options.
    pub fn from_file_with(path: &Path, opts: &urdf::LoadOptions) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let is_urdf = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("urdf") || e.eq_ignore_ascii_case("xml"))
            || path.to_string_lossy().ends_with(".urdf.xacro")
            || path.extension().is_some_and(|e| e == "xacro");
        if is_urdf {
            Ok(urdf::from_urdf_str(&text, path, opts)?)
        } else if urdf::is_wrapper(&text) {
            urdf::from_wrapper_str(&text, path, &opts.packages)
        } else {
            dh_file::from_ron_str(&text, path)
        }
    }

    /// A built-in robot by name, or a robot file (RON or URDF) by path.
    pub fn load(name_or_path: &str) -> Result<Self, RobotError> {
        Self::load_with(name_or_path, &urdf::LoadOptions::from_env())
    }

    /// [`RobotModel::load`] with explicit URDF options (package paths, tip link).
    pub fn load_with(name_or_path: &str, opts: &urdf::LoadOptions) -> Result<Self, RobotError> {
        if let Some(model) = dh_file::builtin(name_or_path, opts)? {
            return Ok(model);
        }
        let path = Path::new(name_or_path);
        if path.is_file() {
            return Self::from_file_with(path, opts);
        }
        Err(RobotError::Unknown {
            name: name_or_path.to_string(),
            known: dh_file::builtin_names().join(", "),
        })
    }
}
