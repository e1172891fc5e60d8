//! `rpar cfv …`: paint a Collision-Free Volume from probe samples, check a robot configuration
//! against it, and print its quality numbers.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use nalgebra::Vector3;
use rpar_core::cfv::{Cfv, Margins, StrokeReport};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{RobotModel, pose};
use serde::Serialize;

use crate::CliError;
use crate::args::parse_joints;
use crate::args::{parse_list, print_json};

/// Arguments of `rpar cfv`.
#[derive(Args, Debug)]
pub struct CfvArgs {
    /// What to do.
    #[command(subcommand)]
    pub op: CfvOp,
}

/// The `cfv` operations.
#[derive(Subcommand, Debug)]
pub enum CfvOp {
    /// Paint a CFV from probe samples (CSV with columns stroke,x,y,z in metres, base frame).
    Paint {
        /// The samples file.
        #[arg(long)]
        samples: PathBuf,
        /// The physical sphere's radius r (m).
        #[arg(long)]
        radius: f64,
        /// Margins "robot,tracking,modelling" (m) subtracted by eq. (3); default 0.002,0.005,0.005.
        #[arg(long)]
        margins: Option<String>,
        /// An existing CFV to paint onto.
        #[arg(long)]
        onto: Option<PathBuf>,
        /// Output CFV file (.json or .ron), written atomically.
        #[arg(long)]
        out: PathBuf,
    },
    /// Check whether the robot's end-effector cylinder (and critical parts) at q are inside.
    Check {
        /// The CFV file.
        #[arg(long)]
        cfv: PathBuf,
        /// Built-in robot name or robot file.
        #[arg(long, default_value = "puma560")]
        robot: String,
        /// Joint angles "q1,…,qn" (rad).
        #[arg(long, allow_hyphen_values = true)]
        q: String,
        /// Containment resolution (m).
        #[arg(long, default_value_t = 0.002)]
        resolution: f64,
    },
    /// Quality numbers of a CFV.
    Stats {
        /// The CFV file.
        #[arg(long)]
        cfv: PathBuf,
        /// Finest box edge for the union volume (m); default: a twentieth of the median radius.
        #[arg(long)]
        edge: Option<f64>,
    },
}

fn parse_margins(text: Option<&str>) -> Result<Margins, CliError> {
    let Some(t) = text else {
        return Ok(Margins::default());
    };
    let v = parse_list("--margins", t, 3)?;
    if v.iter().any(|x| *x < 0.0) {
        return Err(CliError::bad_input("--margins: every margin must be ≥ 0 m"));
    }
    Ok(Margins {
        robot: v[0],
        tracking: v[1],
        modelling: v[2],
    })
}

/// Runs one `cfv` operation.
pub fn run(args: CfvArgs) -> Result<(), CliError> {
    match args.op {
        CfvOp::Paint {
            samples,
            radius,
            margins,
            onto,
            out,
        } => paint(&samples, radius, margins.as_deref(), onto.as_deref(), &out),
        CfvOp::Check {
            cfv,
            robot,
            q,
            resolution,
        } => check(&cfv, &robot, &q, resolution),
        CfvOp::Stats { cfv, edge } => stats(&cfv, edge),
    }
}

/// `rpar cfv paint`: the probe samples painted stroke by stroke at the virtual radius of
/// eq. (3), onto a CFV file or a new CFV.
fn paint(
    samples: &std::path::Path,
    radius: f64,
    margins: Option<&str>,
    onto: Option<&std::path::Path>,
    out: &std::path::Path,
) -> Result<(), CliError> {
    let margins = parse_margins(margins)?;
    if !(radius.is_finite() && radius > 0.0) {
        return Err(CliError::bad_input(
            "--radius: expected the physical sphere's radius in metres, > 0",
        ));
    }
    let r0 = margins.virtual_radius(radius).ok_or_else(|| {
        CliError::bad_input(format!(
            "--radius {radius} m is not larger than the margins ({} m): eq. (3) leaves no sphere",
            margins.total()
        ))
    })?;
    let rows = rpar_core::io::read_csv(samples, &["stroke", "x", "y", "z"])?;
    let mut cfv = match onto {
        Some(p) => Cfv::load(p)?,
        None => Cfv::new(),
    };
    let mut strokes = Vec::new();
    let mut current: Option<f64> = None;
    for (_, r) in &rows {
        if current != Some(r[0]) {
            if let Some(rep) = cfv.end_stroke() {
                strokes.push(rep);
            }
            cfv.begin_stroke();
            current = Some(r[0]);
        }
        cfv.paint_sample(Vector3::new(r[1], r[2], r[3]), r0);
    }
    if let Some(rep) = cfv.end_stroke() {
        strokes.push(rep);
    }
    cfv.save(out)?;
    print_json(&Painted {
        out,
        r: radius,
        r0,
        margins: &margins,
        samples: rows.len(),
        added: strokes.iter().map(|s| s.added).sum(),
        skipped: strokes.iter().map(|s| s.skipped).sum(),
        strokes: &strokes,
        spheres: cfv.len(),
    })
}

/// `rpar cfv paint`'s answer.
#[derive(Serialize)]
struct Painted<'a> {
    out: &'a std::path::Path,
    r: f64,
    r0: f64,
    margins: &'a Margins,
    samples: usize,
    added: usize,
    skipped: usize,
    strokes: &'a [StrokeReport],
    spheres: usize,
}

/// `rpar cfv check`: every critical part of the robot at `q` against the CFV.
fn check(cfv: &std::path::Path, robot: &str, q: &str, resolution: f64) -> Result<(), CliError> {
    let cfv = Cfv::load(cfv)?;
    let robot = RobotModel::load(robot)?;
    let q = parse_joints("--q", q, robot.dof())?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(CliError::bad_input(
            "--resolution: expected a positive length in metres",
        ));
    }
    let mut settings = CheckSettings::default();
    settings.contain.resolution = resolution;
    let v = Validator::new(&robot, &cfv, &[], settings);
    let report = v.report(&q);
    let verdict = v.check(&q);
    let parts = report
        .iter()
        .map(|(name, pose, c)| Part {
            part: name,
            inside: c.inside,
            clearance: c.clearance,
            worst_point: c.worst_point.into(),
            pose: pose::to_rows(pose),
        })
        .collect();
    let ee_pose = robot.end_effector_pose(&q);
    let ee = &robot.end_effector;
    let (_, _, ee_c) = &report[0];
    print_json(&Checked {
        inside: verdict.is_ok(),
        clearance: ee_c.clearance,
        cylinder: Cylinder {
            base: ee_pose.translation.vector.into(),
            axis: pose::z_axis(&ee_pose).into(),
            radius: ee.radius,
            length: ee.length,
        },
        reason: verdict.err().map(|r| r.to_string()),
        parts,
    })
}

/// `rpar cfv stats`: the CFV's union volume, fill and sphericity.
fn stats(cfv: &std::path::Path, edge: Option<f64>) -> Result<(), CliError> {
    let c = Cfv::load(cfv)?;
    let edge = match edge {
        Some(e) if e.is_finite() && e > 0.0 => e,
        Some(_) => {
            return Err(CliError::bad_input(
                "--edge: expected a positive length in metres",
            ));
        }
        None => c.default_quality_edge(),
    };
    print_json(&c.quality(edge))
}

/// `rpar cfv check`'s answer.
#[derive(Serialize)]
struct Checked<'a> {
    inside: bool,
    clearance: f64,
    cylinder: Cylinder,
    reason: Option<String>,
    parts: Vec<Part<'a>>,
}

/// The end-effector's bounding cylinder.
#[derive(Serialize)]
struct Cylinder {
    base: [f64; 3],
    axis: [f64; 3],
    radius: f64,
    length: f64,
}

/// One checked part of the robot.
#[derive(Serialize)]
struct Part<'a> {
    part: &'a str,
    inside: bool,
    clearance: f64,
    worst_point: [f64; 3],
    pose: [[f64; 4]; 4],
}
