//! `rpar learn`, `rpar follow` and `rpar demos`: Class II — learn a curve from traced
//! demonstrations, follow it with a planned tool orientation, and make synthetic traces.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use nalgebra::Vector3;
use rpar_core::cfv::Cfv;
use rpar_core::curve::LearnReport;
use rpar_core::curve::synth::{DemoNoise, KnownCurve, Shape, demonstrate};
use rpar_core::curve::{Demo, LearnSettings, learn};
use rpar_core::follow::{
    FollowError, FollowFailure, FollowSettings, RollAttempt, default_curve_t_tool, follow,
};
use rpar_core::ik::IkBranch;
use rpar_core::io::{format_csv, read_csv, write_atomic};
use rpar_core::job::JobControl;
use rpar_core::rng::SplitMix64;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{RobotModel, pose};
use serde::Serialize;

use crate::CliError;
use crate::args::parse_joints;
use crate::args::{parse_list, print_json};

/// Arguments of `rpar learn`.
#[derive(Args, Debug)]
pub struct LearnArgs {
    /// Demonstrations, CSV `demo,x,y,z` (m, base frame), one row per point in trace order.
    #[arg(long)]
    pub demos: PathBuf,
    /// The picked polyline, CSV `x,y,z`, in order; built from the traces when omitted.
    #[arg(long)]
    pub polyline: Option<PathBuf>,
    /// Spacing of the output samples along the curve (m).
    #[arg(long, default_value_t = 0.005)]
    pub spacing: f64,
    /// The learned curve, CSV `t,x,y,z,sx,sy,sz` (s columns: predictive standard deviations).
    #[arg(long)]
    pub out: PathBuf,
    /// The JSON report (also printed on stdout).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Arguments of `rpar follow`.
#[derive(Args, Debug)]
pub struct FollowArgs {
    /// The curve, CSV `t,x,y,z[,sx,sy,sz]` evenly spaced along the curve (as `rpar learn` writes).
    #[arg(long)]
    pub curve: PathBuf,
    /// Built-in robot name or robot file.
    #[arg(long, default_value = "puma560")]
    pub robot: String,
    /// The CFV file.
    #[arg(long)]
    pub cfv: PathBuf,
    /// The probe tip point "x,y,z" (m) that fixes the start frame's X axis.
    #[arg(long, allow_hyphen_values = true)]
    pub start_x: String,
    /// Curve-to-tool transform "x,y,z,qw,qx,qy,qz"; default: tool z along −X with the
    /// end-effector cylinder's far end on the curve.
    #[arg(long, allow_hyphen_values = true)]
    pub tool: Option<String>,
    /// Tool speed along the curve (m/s).
    #[arg(long, default_value_t = 0.02)]
    pub speed: f64,
    /// Largest joint change between consecutive samples (rad) before it counts as a flip.
    #[arg(long, default_value_t = 0.3)]
    pub max_joint_step: f64,
    /// Seed configuration for the first sample "q1,…,qn" (rad); the robot's home by default.
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<String>,
    /// The joint path, CSV `t,q1,…,qn`.
    #[arg(long)]
    pub out: PathBuf,
    /// The JSON report (also printed on stdout).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// A synthetic shape.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ShapeChoice {
    /// The planar letters "AR", 10 cm tall.
    LettersAr,
    /// A seam across a bent sheet, 60 cm long.
    BentSheet,
}

/// Arguments of `rpar demos`.
#[derive(Args, Debug)]
pub struct DemosArgs {
    /// The shape.
    #[arg(long, value_enum, default_value = "bent-sheet")]
    pub shape: ShapeChoice,
    /// Number of traces.
    #[arg(long, default_value_t = 3)]
    pub count: u32,
    /// Points per trace.
    #[arg(long, default_value_t = 200)]
    pub points: usize,
    /// Noise per axis (m).
    #[arg(long, default_value_t = 0.002)]
    pub noise: f64,
    /// Fraction of gross outliers.
    #[arg(long, default_value_t = 0.0)]
    pub outliers: f64,
    /// Placement "x,y,z" of the shape's origin (m, base frame).
    #[arg(long, default_value = "0.45,-0.3,0.1", allow_hyphen_values = true)]
    pub origin: String,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output CSV `demo,x,y,z`.
    #[arg(long)]
    pub out: PathBuf,
}

fn write(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    write_atomic(path, text.as_bytes())
        .map_err(|e| CliError::bad_input(format!("{}: {e}", path.display())))
}

fn save_report(path: &Option<PathBuf>, report: &impl Serialize) -> Result<(), CliError> {
    match path {
        Some(p) => write(p, &serde_json::to_string_pretty(report)?),
        None => Ok(()),
    }
}

/// `rpar learn`.
pub fn run_learn(a: LearnArgs) -> Result<(), CliError> {
    if !(a.spacing.is_finite() && a.spacing > 0.0) {
        return Err(CliError::bad_input(
            "--spacing: expected a positive length in metres",
        ));
    }
    let demos = rpar_core::curve::read_demos(&a.demos)?;
    let poly = match &a.polyline {
        Some(p) => Some(
            read_csv(p, &["x", "y", "z"])?
                .into_iter()
                .map(|(_, r)| Vector3::new(r[0], r[1], r[2]))
                .collect::<Vec<_>>(),
        ),
        None => None,
    };
    let started = std::time::Instant::now();
    let (curve, report) = learn(
        &demos,
        poly.as_deref(),
        &LearnSettings::default(),
        &JobControl::none(),
    )
    .map_err(|e| CliError::no_solution(format!("{}: {e}", a.demos.display())))?;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    let samples = curve.resample_arc_length(a.spacing);
    let csv = format_csv(
        &["t", "x", "y", "z", "sx", "sy", "sz"],
        samples
            .iter()
            .map(|s| vec![s.t, s.p.x, s.p.y, s.p.z, s.sd.x, s.sd.y, s.sd.z]),
    );
    let report = Learned {
        status: "learned",
        report: &report,
        length: curve.length(),
        samples: samples.len(),
        learning_ms: ms,
    };
    write(&a.out, &csv)?;
    save_report(&a.report, &report)?;
    print_json(&report)
}

/// `rpar learn`'s report: how the curve was learned, and what came of it.
#[derive(Serialize)]
struct Learned<'a> {
    status: &'static str,
    #[serde(flatten)]
    report: &'a LearnReport,
    length: f64,
    samples: usize,
    learning_ms: f64,
}

/// `rpar follow`'s report: `found`, `no_roll` (no roll about the tool axis follows the whole
/// curve) or `error`.
#[derive(Serialize)]
struct Followed<'a> {
    status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    message: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    robot: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    samples: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    roll: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    roll_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    branch: Option<Option<IkBranch>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    duration_s: Option<Option<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    first_failure_at_roll_0: Option<Option<&'a FollowFailure>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    attempts: Option<&'a [RollAttempt]>,
}

impl<'a> Followed<'a> {
    fn status(status: &'static str, message: Option<String>) -> Self {
        Self {
            status,
            message,
            robot: None,
            samples: None,
            roll: None,
            roll_deg: None,
            branch: None,
            duration_s: None,
            first_failure_at_roll_0: None,
            attempts: None,
        }
    }

    fn attempts(mut self, attempts: &'a [RollAttempt]) -> Self {
        self.first_failure_at_roll_0 = Some(attempts.first().and_then(|a| a.failure.as_ref()));
        self.attempts = Some(attempts);
        self
    }
}

/// `rpar follow`.
pub fn run_follow(a: FollowArgs) -> Result<(), CliError> {
    let robot = RobotModel::load(&a.robot)?;
    let cfv = Cfv::load(&a.cfv)?;
    let rows = read_csv(&a.curve, &["t", "x", "y", "z", "sx", "sy", "sz"])
        .or_else(|_| read_csv(&a.curve, &["t", "x", "y", "z"]))?;
    let points: Vec<Vector3<f64>> = rows
        .iter()
        .map(|(_, r)| Vector3::new(r[1], r[2], r[3]))
        .collect();
    let sx = parse_list("--start-x", &a.start_x, 3)?;
    let tip = Vector3::new(sx[0], sx[1], sx[2]);
    let tool = match &a.tool {
        Some(t) => {
            let v = parse_list("--tool", t, 7)?;
            pose::from_xyz_wxyz([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
                .ok_or_else(|| CliError::bad_input("--tool: the quaternion must not be zero"))?
        }
        None => default_curve_t_tool(&robot),
    };
    if !(a.speed.is_finite() && a.speed > 0.0) {
        return Err(CliError::bad_input(
            "--speed: expected a positive speed in m/s",
        ));
    }
    if !(a.max_joint_step.is_finite() && a.max_joint_step > 0.0) {
        return Err(CliError::bad_input(
            "--max-joint-step: expected a positive angle in radians",
        ));
    }
    let settings = FollowSettings {
        speed: a.speed,
        max_joint_step: a.max_joint_step,
        seed: a
            .seed
            .as_deref()
            .map(|s| parse_joints("--seed", s, robot.dof()))
            .transpose()?,
        ..FollowSettings::default()
    };
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    match follow(&v, &points, &tip, &tool, &settings, &JobControl::none()) {
        Ok(out) => {
            let csv = rpar_core::io::path_csv(&out.t, &out.q);
            let report = Followed {
                robot: Some(&robot.name),
                samples: Some(out.q.len()),
                roll: Some(out.roll),
                roll_deg: Some(out.roll.to_degrees()),
                branch: Some(out.branch),
                duration_s: Some(out.t.last().copied()),
                ..Followed::status("found", None)
            }
            .attempts(&out.attempts);
            write(&a.out, &csv)?;
            save_report(&a.report, &report)?;
            print_json(&report)
        }
        Err(e) => {
            let report = match &e {
                FollowError::NoRoll { attempts } => {
                    Followed::status("no_roll", Some(e.to_string())).attempts(attempts)
                }
                other => Followed::status("error", Some(other.to_string())),
            };
            save_report(&a.report, &report)?;
            print_json(&report)?;
            if matches!(e, FollowError::NoRoll { .. }) {
                Err(CliError::no_solution(e.to_string()))
            } else {
                Err(CliError::bad_input(e.to_string()))
            }
        }
    }
}

/// `rpar demos`.
pub fn run_demos(a: DemosArgs) -> Result<(), CliError> {
    let o = parse_list("--origin", &a.origin, 3)?;
    if a.points < 2
        || !(a.noise >= 0.0 && a.noise.is_finite())
        || !(0.0..=1.0).contains(&a.outliers)
    {
        return Err(CliError::bad_input(
            "--points must be ≥ 2, --noise ≥ 0 and --outliers in [0, 1]",
        ));
    }
    let (shape, planar) = match a.shape {
        ShapeChoice::LettersAr => (Shape::LettersAr, true),
        ShapeChoice::BentSheet => (Shape::BentSheet, false),
    };
    let curve = KnownCurve::new(shape, Vector3::new(o[0], o[1], o[2]));
    let mut rng = SplitMix64::new(a.seed);
    let noise = DemoNoise {
        points: a.points,
        sigma: a.noise,
        outliers: a.outliers,
        planar,
        ..DemoNoise::default()
    };
    let demos: Vec<Demo> = (1..=a.count)
        .map(|i| demonstrate(&curve, i, &noise, &mut rng))
        .collect();
    let csv = format_csv(
        &["demo", "x", "y", "z"],
        demos.iter().flat_map(|d| {
            d.points
                .iter()
                .map(move |p| vec![f64::from(d.id), p.x, p.y, p.z])
        }),
    );
    write(&a.out, &csv)?;
    print_json(&Demos {
        out: &a.out,
        demos: a.count,
        points: a.points,
        length: curve.length(),
    })
}

/// `rpar demos`' summary.
#[derive(Serialize)]
struct Demos<'a> {
    out: &'a std::path::Path,
    demos: u32,
    points: usize,
    length: f64,
}
