//! `rpar kin …` and `rpar robots`: forward and inverse kinematics, gravity torque and the
//! Jacobian of a built-in or file robot, as JSON.

use clap::{Args, Subcommand};
use rpar_core::pose;
use rpar_core::{IkError, Joints, RobotModel};
use serde::Serialize;

use crate::CliError;
use crate::args::{parse_joints, parse_list, print_json};

/// Arguments of `rpar kin`.
#[derive(Args, Debug)]
pub struct KinArgs {
    /// What to compute.
    #[command(subcommand)]
    pub op: KinOp,
}

/// Options every `kin` operation shares.
#[derive(Args, Debug, Clone)]
pub struct RobotArg {
    /// A built-in robot name (see `rpar robots`), a robot RON file or a `.urdf` file.
    #[arg(long, default_value = "puma560")]
    pub robot: String,
    /// The tip link of a URDF robot (default: `tool0`, else the deepest link).
    #[arg(long)]
    pub tip: Option<String>,
    /// Where a URDF's `package://NAME/…` meshes are: `NAME=DIR`, repeatable (also searched:
    /// `RPAR_PACKAGE_PATH`, `ROS_PACKAGE_PATH` and the URDF's folders).
    #[arg(long = "package-path", value_name = "NAME=DIR")]
    pub package_path: Vec<String>,
}

impl RobotArg {
    /// Loads the robot with the tip and package paths given.
    pub fn load(&self) -> Result<RobotModel, CliError> {
        let mut opts = rpar_core::robot::urdf::LoadOptions::from_env();
        opts.tip = self.tip.clone();
        for p in &self.package_path {
            let pair = rpar_core::robot::urdf::PackagePaths::parse_pair(p)
                .map_err(|e| CliError::bad_input(format!("--package-path: {e}")))?;
            opts.packages.explicit.push(pair);
        }
        let r = RobotModel::load_with(&self.robot, &opts)?;
        for w in &r.warnings {
            eprintln!("warning: {}: {w}", r.name);
        }
        Ok(r)
    }
}

/// The `kin` operations.
#[derive(Subcommand, Debug)]
pub enum KinOp {
    /// Forward kinematics: the tool pose and every link frame.
    Fk {
        #[command(flatten)]
        robot: RobotArg,
        /// Joint angles "q1,…,qn" in radians.
        #[arg(long, allow_hyphen_values = true)]
        q: String,
    },
    /// Inverse kinematics: every solution inside the joint limits, nearest to the seed first.
    Ik {
        #[command(flatten)]
        robot: RobotArg,
        /// Tool pose "x,y,z,qw,qx,qy,qz" in the world frame (m, unit quaternion).
        #[arg(long, allow_hyphen_values = true)]
        pose: String,
        /// Seed configuration "q1,…,qn" (rad); the robot's home when omitted.
        #[arg(long, allow_hyphen_values = true)]
        seed: Option<String>,
    },
    /// Gravity torque `τ_g(q)` in N·m.
    Gravity {
        #[command(flatten)]
        robot: RobotArg,
        /// Joint angles "q1,…,qn" in radians.
        #[arg(long, allow_hyphen_values = true)]
        q: String,
    },
    /// Geometric Jacobian at the tool point, world frame, rows vx vy vz wx wy wz.
    Jacobian {
        #[command(flatten)]
        robot: RobotArg,
        /// Joint angles "q1,…,qn" in radians.
        #[arg(long, allow_hyphen_values = true)]
        q: String,
    },
}

fn load(robot: &RobotArg) -> Result<RobotModel, CliError> {
    robot.load()
}

#[derive(Serialize)]
struct FkOut {
    pose: [[f64; 4]; 4],
    frames: Vec<[[f64; 4]; 4]>,
    xyz_wxyz: [f64; 7],
    within_limits: bool,
}

#[derive(Serialize)]
struct IkOut<'a> {
    status: &'static str,
    solutions: Vec<Joints>,
    details: &'a [rpar_core::IkSolution],
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

/// Runs one `kin` operation.
pub fn run(args: KinArgs) -> Result<(), CliError> {
    match args.op {
        KinOp::Fk { robot, q } => {
            let r = load(&robot)?;
            let q = parse_joints("--q", &q, r.dof())?;
            let f = r.fk_frames(&q);
            print_json(&FkOut {
                pose: pose::to_rows(&f.tool),
                frames: f.links.iter().map(pose::to_rows).collect(),
                xyz_wxyz: pose::to_xyz_wxyz(&f.tool),
                within_limits: r.within_limits(&q, 0.0),
            })
        }
        KinOp::Ik {
            robot,
            pose: p,
            seed,
        } => {
            let r = load(&robot)?;
            let v = parse_list("--pose", &p, 7)?;
            let target = pose::from_xyz_wxyz([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
                .ok_or_else(|| {
                    CliError::bad_input("--pose: the quaternion (qw,qx,qy,qz) must not be zero")
                })?;
            let seed = match seed {
                Some(s) => parse_joints("--seed", &s, r.dof())?,
                None => r.home,
            };
            match r.ik(&target, &seed) {
                Ok(sols) => print_json(&IkOut {
                    status: "ok",
                    solutions: sols.iter().map(|s| s.q).collect(),
                    details: &sols,
                    error: None,
                }),
                Err(e) => {
                    let status = match e {
                        IkError::OutOfReach { .. } => "out_of_reach",
                        IkError::JointLimits { .. } => "joint_limits",
                        IkError::NotFound { .. } => "not_found",
                        _ => "error",
                    };
                    print_json(&IkOut {
                        status,
                        solutions: vec![],
                        details: &[],
                        error: Some(e.to_string()),
                    })?;
                    Err(CliError::no_solution(e.to_string()))
                }
            }
        }
        KinOp::Gravity { robot, q } => {
            let r = load(&robot)?;
            let q = parse_joints("--q", &q, r.dof())?;
            let tau = r.gravity_torque(&q);
            #[derive(Serialize)]
            struct Gravity {
                tau: Joints,
            }
            print_json(&Gravity { tau })
        }
        KinOp::Jacobian { robot, q } => {
            let r = load(&robot)?;
            let q = parse_joints("--q", &q, r.dof())?;
            let j = r.jacobian(&q);
            let rows: Vec<Vec<f64>> = (0..6)
                .map(|i| (0..j.ncols()).map(|c| j[(i, c)]).collect())
                .collect();
            #[derive(Serialize)]
            struct Jacobian {
                jacobian: Vec<Vec<f64>>,
                manipulability: f64,
            }
            print_json(&Jacobian {
                jacobian: rows,
                manipulability: r.manipulability(&q),
            })
        }
    }
}

/// One built-in robot of `rpar robots`.
#[derive(Serialize)]
struct RobotItem<'a> {
    name: &'a str,
    title: &'a str,
    manufacturer: &'a str,
    source: &'a str,
    dof: usize,
    solver: &'static str,
    joints: Vec<String>,
    tip: &'a str,
    meshes: usize,
    warnings: &'a [String],
    limits_deg: Vec<[f64; 2]>,
    effort_nm: Vec<Option<f64>>,
    mass_kg: f64,
    home: &'a Joints,
}

/// `rpar robots`: the built-in robots with their joints, IK solver and source.
pub fn robots() -> Result<(), CliError> {
    #[derive(Serialize)]
    struct Robots<'a> {
        robots: Vec<RobotItem<'a>>,
    }
    let list = rpar_core::robot::builtins()?;
    let robots = list
        .iter()
        .map(|r| RobotItem {
            name: &r.name,
            title: &r.title,
            manufacturer: &r.manufacturer,
            source: &r.source,
            dof: r.dof(),
            solver: r.solver.label(),
            joints: r.joint_names(),
            tip: &r.tip,
            meshes: (r.visuals.iter())
                .filter(|v| matches!(v.geometry, rpar_core::robot::Geometry::Mesh { .. }))
                .count(),
            warnings: &r.warnings,
            limits_deg: (r.links.iter())
                .map(|l| [l.limits.0.to_degrees(), l.limits.1.to_degrees()])
                .collect(),
            effort_nm: r.effort_limits(),
            mass_kg: r.links.iter().map(|l| l.mass).sum(),
            home: &r.home,
        })
        .collect();
    print_json(&Robots { robots })
}
