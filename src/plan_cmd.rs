//! `rpar plan`: a Class I path through the CFV from start through intermediate goals to the
//! goal, post-processed and timed, written as `t,q1..qn` CSV with a JSON report.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use rpar_core::cfv::Cfv;
use rpar_core::dynamics::Effort;
use rpar_core::io::write_atomic;
use rpar_core::job::JobControl;
use rpar_core::plan::PlanError;
use rpar_core::plan::{
    Neighbourhood, PlanOutcome, Search, SearchTried, TaskSettings, path_length, plan_task,
};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{Joints, RobotModel};
use serde::Serialize;

use crate::CliError;
use crate::args::parse_joints;
use crate::args::{parse_list, print_json};

/// Which planner.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PlannerChoice {
    /// The paper's beam search (§3.3).
    Beam,
    /// RRT-Connect.
    RrtConnect,
}

/// Which beam neighbourhood.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum NeighbourhoodChoice {
    /// The 2n single-joint moves (default).
    Axis,
    /// The full {−ε, 0, +ε}ⁿ set.
    Full,
}

/// Arguments of `rpar plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Built-in robot name or robot file.
    #[arg(long, default_value = "puma560")]
    pub robot: String,
    /// The CFV file (.json or .ron).
    #[arg(long)]
    pub cfv: PathBuf,
    /// Start configuration "q1,…,qn" (rad).
    #[arg(long, allow_hyphen_values = true)]
    pub start: String,
    /// Goal configuration "q1,…,qn" (rad).
    #[arg(long, allow_hyphen_values = true)]
    pub goal: String,
    /// Intermediate goals in order (repeat the option).
    #[arg(long, allow_hyphen_values = true)]
    pub via: Vec<String>,
    /// The planner.
    #[arg(long, value_enum, default_value = "beam")]
    pub planner: PlannerChoice,
    /// Beam width k.
    #[arg(long, default_value_t = 8)]
    pub beam: usize,
    /// Perturbation ε: one angle or six, in radians.
    #[arg(long, default_value = "0.05", allow_hyphen_values = true)]
    pub eps: String,
    /// Beam neighbourhood.
    #[arg(long, value_enum, default_value = "axis")]
    pub neighbourhood: NeighbourhoodChoice,
    /// Beam: coarse to fine, searching at this multiple of ε first and refining at ε; `auto`
    /// (the default) picks it per leg (the largest C ≤ 4 at which the start and the goal can
    /// take a C·ε step inside the CFV); 1: the plain search at ε alone.
    #[arg(long, default_value = "auto", value_parser = parse_coarse)]
    pub coarse: u32,
    /// Beam: the paper's §3.3 search exactly: no coarse stage, and "beam exhausted" when every
    /// path dies (overrides --coarse and --no-backtrack).
    #[arg(long)]
    pub paper: bool,
    /// Beam: threads that check each iteration's candidates (0: `RPAR_THREADS`, or one per core). The path is the
    /// same whatever the count.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Beam: stop with "beam exhausted" when every path dies, as the paper's search does,
    /// instead of going on from the frontier of unchecked neighbours.
    #[arg(long)]
    pub no_backtrack: bool,
    /// Beam: the CFV's guide, radians of ranking for each reach of the end-effector's way to
    /// the goal through the CFV (default: 32 for the default search with the factor left to
    /// rpar, none otherwise; 0: rank by the joint distance alone, as the paper does).
    #[arg(long)]
    pub guide: Option<f64>,
    /// Iteration limit per leg.
    #[arg(long, default_value_t = 20_000)]
    pub max_iterations: usize,
    /// Time limit per leg (s).
    #[arg(long, default_value_t = 30.0)]
    pub max_time: f64,
    /// Rounds of validated corner cutting after shortcutting (0 to keep the shortcut path).
    #[arg(long, default_value_t = 2)]
    pub smooth: usize,
    /// Sample period of the timed path (s).
    #[arg(long, default_value_t = 0.01)]
    pub dt: f64,
    /// Fraction of the robot's speed limits to use (0–1].
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// The timed path, CSV `t,q1,…,qn`.
    #[arg(long)]
    pub out: PathBuf,
    /// The JSON report (also printed on stdout).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// `--coarse`: `auto` (0) or a factor of at least 1.
fn parse_coarse(s: &str) -> Result<u32, CoarseError> {
    if s == "auto" {
        return Ok(0);
    }
    match s.parse::<u32>() {
        Ok(c) if c >= 1 => Ok(c),
        _ => Err(CoarseError(s.to_string())),
    }
}

/// A `--coarse` that is neither `auto` nor a factor.
#[derive(Debug, thiserror::Error)]
#[error("expected `auto` or a whole factor of at least 1 (1: no coarse stage), found `{0}`")]
struct CoarseError(String);

/// One leg of `rpar plan`'s report.
#[derive(Serialize)]
struct PlanLeg {
    leg: usize,
    search: &'static str,
    coarse: u32,
    threads: usize,
    tried: Vec<SearchTried>,
    guided: bool,
    from_goal: bool,
    iterations: usize,
    expanded: usize,
    validity_checks: u64,
    planning_ms: f64,
    refills: usize,
    raw_waypoints: usize,
    raw_joint_path_length: f64,
    waypoints: usize,
    joint_path_length: f64,
}

impl PlanLeg {
    fn of(leg: usize, o: &PlanOutcome, post: &[Joints]) -> Self {
        Self {
            leg,
            search: o.stats.search,
            coarse: o.stats.coarse,
            threads: o.stats.threads,
            tried: o.stats.tried.clone(),
            guided: o.stats.guided,
            from_goal: o.stats.from_goal,
            iterations: o.stats.iterations,
            expanded: o.stats.expanded,
            validity_checks: o.stats.validity_checks,
            planning_ms: o.stats.planning_ms,
            refills: o.stats.refills,
            raw_waypoints: o.waypoints.len(),
            raw_joint_path_length: o.joint_path_length,
            waypoints: post.len(),
            joint_path_length: path_length(post),
        }
    }
}

/// `rpar plan`'s report when every leg was planned.
#[derive(Serialize)]
struct PlanFound<'a> {
    status: &'static str,
    planner: &'a str,
    robot: &'a str,
    iterations: usize,
    expanded: usize,
    validity_checks: u64,
    planning_ms: f64,
    refills: usize,
    waypoints: &'a [Joints],
    joint_path_length: f64,
    cost: f64,
    effort: &'a Effort,
    duration_s: f64,
    samples: usize,
    legs: Vec<PlanLeg>,
}

/// `rpar plan`'s report when a leg has no path: the planner's error with the leg and message.
#[derive(Serialize)]
struct PlanFailed<'a> {
    #[serde(flatten)]
    error: &'a PlanError,
    planner: &'static str,
    failed_leg: usize,
    message: String,
}

fn planner_name(s: &TaskSettings) -> &'static str {
    match s.planner {
        rpar_core::plan::PlannerChoice::Beam { .. } => "beam",
        rpar_core::plan::PlannerChoice::RrtConnect => "rrt-connect",
    }
}

fn save_report(path: &Option<PathBuf>, report: &impl Serialize) -> Result<(), CliError> {
    if let Some(p) = path {
        let text = serde_json::to_string_pretty(report)?;
        write_atomic(p, text.as_bytes())
            .map_err(|e| CliError::bad_input(format!("{}: {e}", p.display())))?;
    }
    Ok(())
}

/// Runs `rpar plan`.
pub fn run(a: PlanArgs) -> Result<(), CliError> {
    let robot = RobotModel::load(&a.robot)?;
    let cfv = Cfv::load(&a.cfv)?;
    let mut configs = vec![parse_joints("--start", &a.start, robot.dof())?];
    for v in &a.via {
        configs.push(parse_joints("--via", v, robot.dof())?);
    }
    configs.push(parse_joints("--goal", &a.goal, robot.dof())?);
    let eps_values = parse_list("--eps", &a.eps, a.eps.split(',').count())?;
    rpar_core::plan::eps_from(&eps_values)
        .map_err(|e| CliError::bad_input(format!("--eps: {e}")))?;
    if a.beam == 0 {
        return Err(CliError::bad_input(
            "--beam: the beam width must be at least 1",
        ));
    }
    let settings = TaskSettings {
        planner: match a.planner {
            PlannerChoice::Beam => rpar_core::plan::PlannerChoice::Beam {
                k: a.beam,
                eps_deg: eps_values.iter().map(|e| e.to_degrees()).collect(),
                neighbourhood: match a.neighbourhood {
                    NeighbourhoodChoice::Axis => Neighbourhood::Axis,
                    NeighbourhoodChoice::Full => Neighbourhood::Full,
                },
                coarse: a.coarse,
                threads: a.threads,
                backtrack: !a.no_backtrack,
                search: if a.paper {
                    Search::Paper
                } else {
                    Search::Default
                },
                guide: a.guide,
            },
            PlannerChoice::RrtConnect => rpar_core::plan::PlannerChoice::RrtConnect,
        },
        max_iterations: a.max_iterations,
        max_time_s: a.max_time,
        smooth: a.smooth,
        dt: a.dt,
        speed: a.speed,
    };
    settings
        .check()
        .map_err(|e| CliError::bad_input(format!("planner settings: {e}")))?;
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let plan = match plan_task(&robot, &v, &configs, &settings, &JobControl::none()) {
        Ok(p) => p,
        Err((leg, e)) => {
            let report = PlanFailed {
                error: &e,
                planner: planner_name(&settings),
                failed_leg: leg,
                message: e.to_string(),
            };
            save_report(&a.report, &report)?;
            print_json(&report)?;
            return Err(CliError::no_solution(format!("leg {leg}: {e}")));
        }
    };
    let legs = &plan.legs;
    let csv = rpar_core::io::path_csv(&plan.timed.t, &plan.timed.q);
    let report = PlanFound {
        status: "found",
        planner: &plan.planner,
        robot: &robot.name,
        iterations: legs.iter().map(|l| l.stats.iterations).sum(),
        expanded: legs.iter().map(|l| l.stats.expanded).sum(),
        validity_checks: legs.iter().map(|l| l.stats.validity_checks).sum(),
        planning_ms: legs.iter().map(|l| l.stats.planning_ms).sum(),
        refills: legs.iter().map(|l| l.stats.refills).sum(),
        waypoints: &plan.waypoints,
        joint_path_length: plan.joint_path_length,
        cost: plan.cost,
        effort: &plan.effort,
        duration_s: plan.timed.duration,
        samples: plan.timed.t.len(),
        legs: (legs.iter().zip(&plan.leg_waypoints).enumerate())
            .map(|(i, (o, post))| PlanLeg::of(i, o, post))
            .collect(),
    };
    write_atomic(&a.out, csv.as_bytes())
        .map_err(|e| CliError::bad_input(format!("{}: {e}", a.out.display())))?;
    save_report(&a.report, &report)?;
    print_json(&report)
}
