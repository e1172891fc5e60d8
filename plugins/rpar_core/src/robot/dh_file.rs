//! The DH robot file format of `assets/robots/*.ron` (standard DH, angles in degrees as makers
//! publish them), turned into the general chain, and the built-in robots.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

use super::{
    BoundingCylinder, CriticalPart, Dh, DhChain, JointKind, Joints, Link, RobotError, RobotModel,
    Solver, urdf,
};
use crate::kinematics::LinkFrame;
use crate::pose::{self, Pose};

/// Number of joints of a DH robot file.
const DH_DOF: usize = 6;

/// The built-in DH robots: name and the RON text of their file in `assets/robots/`.
pub const BUILTINS: &[(&str, &str)] = &[
    (
        "puma560",
        include_str!("../../../../assets/robots/puma560.ron"),
    ),
    (
        "irb120",
        include_str!("../../../../assets/robots/irb120.ron"),
    ),
    (
        "kr6r900",
        include_str!("../../../../assets/robots/kr6r900.ron"),
    ),
];

/// The RON text of a built-in DH robot.
pub fn builtin_source(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The names of every built-in robot.
pub fn builtin_names() -> Vec<&'static str> {
    BUILTINS
        .iter()
        .map(|(n, _)| *n)
        .chain(urdf::BUILTIN_URDFS.iter().map(|b| b.name))
        .collect()
}

/// The built-in robot `name`, if it is one.
pub(super) fn builtin(
    name: &str,
    opts: &urdf::LoadOptions,
) -> Result<Option<RobotModel>, RobotError> {
    if let Some(text) = builtin_source(name) {
        let path = PathBuf::from(format!("assets/robots/{name}.ron"));
        return from_ron_str(text, &path).map(Some);
    }
    urdf::builtin(name, opts)
}

/// Every built-in robot, parsed.
pub fn builtins() -> Result<Vec<RobotModel>, RobotError> {
    let opts = urdf::LoadOptions::from_env();
    builtin_names()
        .into_iter()
        .map(|n| RobotModel::load_with(n, &opts))
        .collect()
}

/// Parses a DH robot file; `path` names the source in errors.
pub(super) fn from_ron_str(text: &str, path: &Path) -> Result<RobotModel, RobotError> {
    let file: RobotFile = crate::io::from_ron(
        text,
        path,
        "a robot description, see assets/robots/puma560.ron",
    )?;
    file.into_model(path)
}

// ---------------------------------------------------------------------------------------------
// File format. Angles are in degrees in files (as makers publish them), radians everywhere else.

#[derive(Deserialize)]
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

#[derive(Deserialize)]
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

#[derive(Deserialize)]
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
    /// The largest joint torque (N·m), when the robot's data gives one.
    #[serde(default)]
    effort_nm: Option<f64>,
    #[serde(default)]
    mass: f64,
    #[serde(default)]
    com: [f64; 3],
    /// `[Ixx, Iyy, Izz, Ixy, Iyz, Ixz]` about the centre of mass, link frame (the Robotics
    /// Toolbox order).
    #[serde(default)]
    inertia: [f64; 6],
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct PoseFile {
    #[serde(default)]
    pub(super) xyz: [f64; 3],
    #[serde(default)]
    pub(super) rpy_deg: [f64; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CylinderFile {
    pub(super) radius: f64,
    pub(super) length: f64,
    #[serde(default)]
    pub(super) xyz: [f64; 3],
    #[serde(default)]
    pub(super) rpy_deg: [f64; 3],
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

impl PoseFile {
    pub(super) fn to_pose(&self) -> Pose {
        pose::from_xyz_rpy(self.xyz, self.rpy_deg.map(f64::to_radians))
    }
}

/// What a joint of a DH file gives a link besides its DH parameters: limits, speed,
/// acceleration, torque limit, mass, centre of mass and inertia (in its DH frame).
struct JointProps {
    limits: (f64, f64),
    vmax: f64,
    amax: f64,
    effort: Option<f64>,
    mass: f64,
    com: Vector3<f64>,
    inertia: Matrix3<f64>,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl JointFile {
    /// The joint checked: its DH parameters and its properties, or the field that is wrong
    /// (`joints[i].…`) and what was expected.
    fn checked(&self, i: usize) -> Result<(Dh, JointProps), (String, String)> {
        let j = self;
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
            return Err((format!("joints[{i}]"), "every number must be finite".into()));
        }
        if j.limits_deg.0 >= j.limits_deg.1 {
            return Err((
                field("limits_deg"),
                format!(
                    "expected (min, max) with min < max, found {:?}",
                    j.limits_deg
                ),
            ));
        }
        if j.vmax_deg_s <= 0.0 {
            return Err((field("vmax_deg_s"), "expected a positive speed".into()));
        }
        if j.amax_deg_s2 <= 0.0 {
            return Err((
                field("amax_deg_s2"),
                "expected a positive acceleration".into(),
            ));
        }
        if j.mass < 0.0 {
            return Err((field("mass"), "expected a mass ≥ 0 kg".into()));
        }
        if j.effort_nm.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
            return Err((
                field("effort_nm"),
                "expected a positive torque in N·m".into(),
            ));
        }
        let [ixx, iyy, izz, ixy, iyz, ixz] = j.inertia;
        let inertia = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let eig = inertia.symmetric_eigenvalues();
        if eig.iter().any(|&e| e < -1e-12) {
            return Err((
                field("inertia"),
                "expected a positive semi-definite inertia [Ixx, Iyy, Izz, Ixy, Iyz, Ixz]".into(),
            ));
        }
        Ok((
            Dh {
                d: j.d,
                a: j.a,
                alpha: j.alpha_deg.to_radians(),
                offset: j.offset_deg.to_radians(),
                sign: 1.0,
            },
            JointProps {
                limits: (j.limits_deg.0.to_radians(), j.limits_deg.1.to_radians()),
                vmax: j.vmax_deg_s.to_radians(),
                amax: j.amax_deg_s2.to_radians(),
                effort: j.effort_nm,
                mass: j.mass,
                com: Vector3::from(j.com),
                inertia,
            },
        ))
    }
}

/// The links of the chain: each joint's frame from the DH table, its inertial data moved from
/// DH frame i (link frame i followed by `Tx(a_i)·Rx(α_i)`, `after[i]`) into link frame i.
fn dh_links(dh: &[Dh; DH_DOF], props: Vec<JointProps>, after: &[Pose]) -> Vec<Link> {
    dh.iter()
        .zip(props)
        .enumerate()
        .map(|(i, (d, p))| {
            let prev = if i == 0 {
                Pose::identity()
            } else {
                after[i - 1]
            };
            let x = after[i];
            let r = x.rotation.to_rotation_matrix();
            Link {
                joint: format!("joint_{}", i + 1),
                name: format!("link_{}", i + 1),
                kind: JointKind::Revolute,
                origin: prev * d.before_joint(),
                origin_frame: LinkFrame::from_pose(&(prev * d.before_joint())),
                axis_kind: crate::kinematics::AxisKind::of(&Vector3::z()),
                axis: Vector3::z(),
                limits: p.limits,
                vmax: p.vmax,
                amax: p.amax,
                effort: p.effort,
                mass: p.mass,
                com: (x * nalgebra::Point3::from(p.com)).coords,
                inertia: r.matrix() * p.inertia * r.matrix().transpose(),
            }
        })
        .collect()
}

impl RobotFile {
    /// The home joints (zeros when the file gives none), or what is wrong with them.
    fn home(&self) -> Result<Joints, (String, String)> {
        let h = &self.home_deg;
        match h.len() {
            0 => Ok(Joints::zeros(DH_DOF)),
            DH_DOF if finite(h) => Ok(Joints::from_fn(DH_DOF, |i| h[i].to_radians())),
            _ => Err((
                "home_deg".into(),
                format!("expected {DH_DOF} finite angles, found {}", h.len()),
            )),
        }
    }

    /// The critical parts, their offsets moved from DH frames into link frames (`after`).
    fn critical_parts(&self, after: &[Pose]) -> Result<Vec<CriticalPart>, (String, String)> {
        let tool_frame = DH_DOF + 1;
        let mut parts = Vec::with_capacity(self.critical.len());
        for (i, c) in self.critical.iter().enumerate() {
            if c.frame > tool_frame {
                return Err((
                    format!("critical[{i}].frame"),
                    format!(
                        "expected 0..=6 for a DH frame or {tool_frame} for the tool, found {}",
                        c.frame
                    ),
                ));
            }
            if !c.shape.is_valid() || !finite(&c.xyz) || !finite(&c.rpy_deg) {
                return Err((
                    format!("critical[{i}].shape"),
                    "expected positive, finite dimensions".into(),
                ));
            }
            let offset = pose::from_xyz_rpy(c.xyz, c.rpy_deg.map(f64::to_radians));
            parts.push(CriticalPart {
                name: c.name.clone(),
                frame: c.frame,
                shape: c.shape,
                offset: if (1..=DH_DOF).contains(&c.frame) {
                    after[c.frame - 1] * offset
                } else {
                    offset
                },
            });
        }
        Ok(parts)
    }

    /// A name and six joints.
    fn check_name_and_joints(&self) -> Result<(), (String, String)> {
        if self.name.trim().is_empty() {
            return Err(("name".into(), "must not be empty".into()));
        }
        if self.joints.len() != DH_DOF {
            return Err((
                "joints".into(),
                format!(
                    "expected {DH_DOF} revolute joints, found {}",
                    self.joints.len()
                ),
            ));
        }
        Ok(())
    }

    /// An end effector of positive size and a finite gravity.
    fn check_end_effector_and_gravity(&self) -> Result<(), (String, String)> {
        let ee = &self.end_effector;
        if !(ee.radius > 0.0 && ee.length > 0.0 && ee.radius.is_finite() && ee.length.is_finite()) {
            return Err((
                "end_effector".into(),
                "expected a radius and a length > 0 m".into(),
            ));
        }
        if !finite(&self.gravity) {
            return Err(("gravity".into(), "every number must be finite".into()));
        }
        Ok(())
    }

    fn into_model(self, path: &Path) -> Result<RobotModel, RobotError> {
        let invalid = |(field, message): (String, String)| RobotError::Invalid {
            path: path.to_path_buf(),
            field,
            message,
        };
        self.check_name_and_joints().map_err(invalid)?;
        let (dhs, props): (Vec<Dh>, Vec<JointProps>) = self
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| j.checked(i))
            .collect::<Result<Vec<_>, _>>()
            .map_err(invalid)?
            .into_iter()
            .unzip();
        self.check_end_effector_and_gravity().map_err(invalid)?;
        let dh: [Dh; DH_DOF] = dhs
            .try_into()
            .map_err(|_| invalid(("joints".into(), format!("expected {DH_DOF} joints"))))?;
        let after: Vec<Pose> = dh.iter().map(Dh::after_joint).collect();
        let links = dh_links(&dh, props, &after);
        let home = self.home().map_err(invalid)?;
        let critical_parts = self.critical_parts(&after).map_err(invalid)?;
        let chain = DhChain {
            base_t_0: Pose::identity(),
            dh,
            t6_t_flange: Pose::identity(),
            exact: true,
        };
        let solver = crate::ik::classify_dh(&chain).unwrap_or(Solver::Numerical);
        let ee = &self.end_effector;
        let model = RobotModel {
            name: self.name,
            title: self.title,
            manufacturer: self.manufacturer,
            source: self.source,
            gravity: Vector3::from(self.gravity),
            mount: self.mount.to_pose(),
            links,
            flange: after[DH_DOF - 1],
            flange_cache: (LinkFrame::from_pose(&after[DH_DOF - 1]), after[DH_DOF - 1]),
            tip: "flange".into(),
            tool: self.tool.to_pose(),
            end_effector: BoundingCylinder {
                radius: ee.radius,
                length: ee.length,
                tool_t_cylinder: pose::from_xyz_rpy(ee.xyz, ee.rpy_deg.map(f64::to_radians)),
            },
            home,
            critical_parts,
            solver,
            visuals: Vec::new(),
            off_chain: Vec::new(),
            warnings: Vec::new(),
        };
        if !model.within_limits(&model.home, 1e-9) {
            return Err(invalid((
                "home_deg".into(),
                "the home configuration is outside the joint limits".into(),
            )));
        }
        Ok(model)
    }
}
