//! The typed reports, each built in one place: a scene's run ([`RunReport`], `report.json`) with
//! its tasks, curves, expectations and registration; a robot's measures over a run
//! ([`Measures`]), which are a comparison's row ([`CompareRow`], `compare.json`) and a
//! placement's cell ([`PlacementCell`], `placement.json`). The JSON is what serde writes of
//! these types: a field renamed here is renamed in every file and table at once, and the
//! compiler finds every reader.

use std::path::PathBuf;

use rpar_core::cfv::CfvQuality;
use rpar_core::curve::LearnReport;
use rpar_core::dynamics::Effort;
use rpar_core::follow::FollowFailure;
use rpar_core::plan::{PlanError, SearchTried};
use rpar_scene::{Expectation, PoseSpec};
use serde::Serialize;

/// `report.json` of `rpar run`: a scene's run.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    /// The scene file as given.
    pub scene: String,
    /// Its title.
    pub title: String,
    /// The robot's name.
    pub robot: String,
    /// The CFV's size and quality.
    pub cfv: CfvReport,
    /// Each Class I task, in the scene's order.
    pub tasks: Vec<TaskReport>,
    /// Each Class II curve, in the scene's order.
    pub curves: Vec<CurveReport>,
    /// Each expectation of the scene with its outcome.
    pub expectations: Vec<ExpectationOutcome>,
    /// Whether every expectation holds.
    pub all_expectations_hold: bool,
    /// The files written, in order (the report itself not among them).
    pub files: Vec<String>,
    /// Seconds the run took.
    pub run_s: f64,
    /// With a registration: how the robot was registered and what it moved.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub registration: Option<RegistrationReport>,
}

/// The CFV of a run.
#[derive(Clone, Debug, Serialize)]
pub struct CfvReport {
    /// Spheres kept.
    pub spheres: usize,
    /// Union volume, fill and sphericity.
    pub quality: CfvQuality,
}

/// A Class I task's outcome.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum TaskReport {
    /// Every leg was planned.
    Found(Box<FoundTask>),
    /// A leg has no path.
    NoPath(NoPathTask),
}

impl TaskReport {
    /// The task's name.
    pub fn name(&self) -> &str {
        match self {
            Self::Found(f) => &f.name,
            Self::NoPath(n) => &n.name,
        }
    }

    /// The found task, if it was found.
    pub fn found(&self) -> Option<&FoundTask> {
        match self {
            Self::Found(f) => Some(f),
            Self::NoPath(_) => None,
        }
    }
}

/// A task whose every leg was planned.
#[derive(Clone, Debug, Serialize)]
pub struct FoundTask {
    /// The task's name.
    pub name: String,
    /// The planner that planned it.
    pub planner: String,
    /// Its configurations (degrees).
    pub configurations_deg: Vec<Vec<f64>>,
    /// Iterations over the legs.
    pub iterations: usize,
    /// Validity checks over the legs.
    pub validity_checks: u64,
    /// Planning time over the legs (ms).
    pub planning_ms: f64,
    /// Beam refills over the legs.
    pub refills: usize,
    /// Fine points the CFV forces between the task's stops: corners no blend radius down to
    /// 0.5 mm can cut inside it.
    pub forced_fine_stops: usize,
    /// Where they are.
    pub forced_fine_stops_at: Vec<ForcedStop>,
    /// Each leg.
    pub legs: Vec<LegReport>,
    /// Waypoints of the joined path.
    pub waypoints: usize,
    /// Joint-space length (rad).
    pub joint_path_length: f64,
    /// The timed path's duration (s).
    pub duration_s: f64,
    /// Gravity effort of the joined path.
    pub effort: Effort,
    /// Cost under the gravity-effort cost.
    pub cost: f64,
}

/// A fine point the CFV forces.
#[derive(Clone, Debug, Serialize)]
pub struct ForcedStop {
    /// The waypoint's index.
    pub waypoint: usize,
    /// The tool's position there (m, B).
    pub tool_xyz: [f64; 3],
}

/// One leg of a found task.
#[derive(Clone, Debug, Serialize)]
pub struct LegReport {
    /// Which search ran (see `PlanStats::search`).
    pub search: String,
    /// The coarse factor it ran at.
    pub coarse: u32,
    /// Every search planned and post-processed for the leg, the one kept marked (empty: the
    /// first search alone; see `PlanStats::tried`).
    pub tried: Vec<SearchTried>,
    /// The kept path's search ranked by the CFV's guide.
    pub guided: bool,
    /// Planning time (ms).
    pub planning_ms: f64,
    /// Iterations.
    pub iterations: usize,
    /// Waypoints as planned.
    pub raw_waypoints: usize,
    /// Waypoints after shortcutting and smoothing.
    pub waypoints: usize,
    /// The search from the goal back found it (the default search runs from both ends when
    /// the forward search runs long).
    pub from_goal: bool,
}

/// A task with a leg that has no path.
#[derive(Clone, Debug, Serialize)]
pub struct NoPathTask {
    /// The task's name.
    pub name: String,
    /// The leg (0-based).
    pub failed_leg: usize,
    /// Why, for people.
    pub message: String,
    /// Why.
    pub error: PlanError,
}

/// Whether a curve was learned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CurveStatus {
    /// Learned (and followed, when the scene follows it).
    Learned,
    /// Learning or following failed: the message says which and why.
    Failed,
}

/// A Class II curve's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct CurveReport {
    /// The curve's name.
    pub name: String,
    /// Learned, or failed.
    pub status: CurveStatus,
    /// Why it failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// How it was learned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learned: Option<LearnReport>,
    /// The learned curve's length (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    /// Against the true seam of synthetic demonstrations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orthogonal_error: Option<OrthogonalError>,
    /// The followed path.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub follow: Option<FollowReport>,
}

/// A learned curve against the true one.
#[derive(Clone, Debug, Serialize)]
pub struct OrthogonalError {
    /// RMS orthogonal distance (m).
    pub rms: f64,
    /// Largest orthogonal distance (m).
    pub max: f64,
    /// Distances of the learned ends from the true ends (m).
    pub end_gaps: [f64; 2],
}

/// That a follow path was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FollowStatus {
    /// Found.
    Found,
}

/// A followed curve.
#[derive(Clone, Debug, Serialize)]
pub struct FollowReport {
    /// Found.
    pub status: FollowStatus,
    /// Samples along the curve.
    pub samples: usize,
    /// The roll that works (degrees).
    pub roll_deg: f64,
    /// The timed path's duration (s).
    pub duration_s: Option<f64>,
    /// Where the first roll tried (0) failed, if it did.
    pub first_failure_at_roll_0: Option<FollowFailure>,
}

/// What an expectation found.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Got {
    /// Whether a task was found or followed (`None`: no such task).
    Flag(Option<bool>),
    /// A number of a task or curve (`None`: none to read).
    Number(Option<f64>),
    /// A count.
    Count(usize),
}

/// An expectation and its outcome.
#[derive(Clone, Debug, Serialize)]
pub struct ExpectationOutcome {
    /// The expectation as written.
    pub expect: Expectation,
    /// Whether it holds.
    pub ok: bool,
    /// What was found.
    pub got: Got,
}

/// A scene's registration, in its run's report.
#[derive(Clone, Debug, Serialize)]
pub struct RegistrationReport {
    /// `pairs` or `touch`.
    pub from: String,
    /// RMS residual (mm).
    pub rms_mm: f64,
    /// RMS rotation residual (degrees).
    pub rms_deg: f64,
    /// 1σ of the mount's position (mm).
    pub sigma_mm: f64,
    /// 1σ of the mount's rotation (degrees).
    pub sigma_deg: f64,
    /// The mount the tasks were solved and planned at.
    pub mount: Option<PoseSpec>,
    /// The mount it replaced.
    pub previous_mount: Option<PoseSpec>,
    /// How far each task's configurations moved.
    pub configurations_moved_rad: Vec<MovedTask>,
}

/// One task's configurations moved by a registration.
#[derive(Clone, Debug, Serialize)]
pub struct MovedTask {
    /// The task.
    pub task: String,
    /// Each configuration's move (rad; `None` where the previous mount did not reach it).
    pub moved_rad: Vec<Option<f64>>,
}

/// A robot's measures over a run of a scene's tasks and curves: a comparison's row and a
/// placement's cell.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Measures {
    /// Legs planned.
    pub legs_found: usize,
    /// Legs in all.
    pub legs: usize,
    /// Planning time over the found tasks (ms).
    pub planning_ms: f64,
    /// Cycle time: the found tasks' and the followed curves' durations (s).
    pub cycle_s: f64,
    /// Joint-space length of the found tasks (rad).
    pub joint_path_rad: f64,
    /// Gravity effort of the found tasks (J).
    pub effort: f64,
    /// Peak gravity torque per joint over the found tasks (N·m).
    pub peak_torque_nm: Vec<f64>,
    /// Each joint's torque limit, where the robot's data gives one (N·m).
    pub torque_limits_nm: Vec<Option<f64>>,
    /// The largest share of a joint's limit the peak torque takes.
    pub peak_torque_ratio: Option<f64>,
    /// Which joint (1-based).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_torque_joint: Option<usize>,
    /// The smallest manipulability `√det(J·Jᵀ)` along the found paths.
    pub min_manipulability: Option<f64>,
    /// The end effector's smallest clearance inside the CFV along the found paths (m).
    pub min_clearance_m: Option<f64>,
    /// Curves followed.
    pub curves_followed: usize,
    /// Curves the scene follows (those it only learns are not counted; one whose learning
    /// failed is, since it cannot be followed).
    pub curves: usize,
}

impl Measures {
    /// Every leg found and every curve followed.
    pub fn complete(&self) -> bool {
        self.legs_found == self.legs && self.curves_followed == self.curves
    }
}

/// A comparison row's outcome.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RowStatus {
    /// Every task and curve done.
    Ok,
    /// Run, but some leg or curve failed.
    Incomplete,
    /// A task configuration is out of its reach inside the CFV.
    Unreachable,
    /// The robot could not be loaded or run.
    Error,
}

impl RowStatus {
    /// As written in the JSON and the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Incomplete => "incomplete",
            Self::Unreachable => "unreachable",
            Self::Error => "error",
        }
    }
}

/// A task configuration a robot cannot take.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Unreachable {
    /// The task.
    pub task: String,
    /// The configuration (0-based).
    pub configuration: usize,
    /// Always false: the list holds only the unreachable ones.
    pub reachable: bool,
    /// Why.
    pub why: String,
}

/// One candidate of a comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CompareRow {
    /// The robot as given.
    pub robot: String,
    /// Its outcome.
    pub status: RowStatus,
    /// Why it could not be loaded or run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Its title.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// For each task configuration in order, whether it reaches it inside the CFV.
    pub configurations_reachable: Vec<bool>,
    /// The configurations it does not reach, with why.
    pub unreachable: Vec<Unreachable>,
    /// Its run folder (`scene.ron`, `report.json`, paths, programs, plots).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub folder: Option<PathBuf>,
    /// What its run measured.
    #[serde(flatten)]
    pub run: Option<Measures>,
}

impl CompareRow {
    /// Why it is not `ok`, for people: the first unreachable configuration, or the error.
    pub fn why(&self) -> Option<String> {
        self.unreachable
            .first()
            .map(|u| format!("{} #{}: {}", u.task, u.configuration, u.why))
            .or_else(|| self.error.clone())
    }
}

/// `compare.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CompareReport {
    /// The scene compared on.
    pub scene: String,
    /// One row per candidate, in the order given.
    pub robots: Vec<CompareRow>,
    /// The robot that does everything with the shortest cycle, ties broken by effort.
    pub best: Option<String>,
}

impl CompareReport {
    /// The best row: every task done, the shortest cycle, then the least effort.
    pub fn best_of(rows: &[CompareRow]) -> Option<String> {
        rows.iter()
            .filter(|r| r.status == RowStatus::Ok)
            .filter_map(|r| r.run.as_ref().map(|m| (r, m)))
            .min_by(|(_, a), (_, b)| {
                a.cycle_s
                    .total_cmp(&b.cycle_s)
                    .then(a.effort.total_cmp(&b.effort))
            })
            .map(|(r, _)| r.robot.clone())
    }
}

/// The placement grid searched.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GridReport {
    /// Corners of the rectangle of B (m).
    pub x0: f64,
    /// See `x0`.
    pub y0: f64,
    /// See `x0`.
    pub x1: f64,
    /// See `x0`.
    pub y1: f64,
    /// Spacing of the cells (m).
    pub step: f64,
    /// Spacing of the yaws (degrees).
    pub yaw_step_deg: f64,
}

/// One cell of a placement search: its best yaw's run, or why no yaw does every task.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlacementCell {
    /// Centre in B (m).
    pub x: f64,
    /// Centre in B (m).
    pub y: f64,
    /// The best yaw (degrees), when some yaw does every task.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
    /// Why no yaw does (the first yaw's reason), or that every yaw that might was pruned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
    /// When no yaw planned does every task and some were pruned: the lowest lower bound on a
    /// pruned yaw's cycle (s), over the best placement's cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cycle_at_least_s: Option<f64>,
    /// Yaws reachable but not planned: their cycle's lower bound was over the grid's first
    /// round's best cycle or the cell's own best, so they could not have beaten it. The cell's
    /// cycle is then the best of the yaws planned.
    #[serde(skip_serializing_if = "is_zero")]
    pub yaws_pruned: usize,
    /// The best yaw's measures (its `cycle_s` is the cell's score).
    #[serde(flatten)]
    pub run: Option<Measures>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl PlacementCell {
    /// The cell's best yaw (degrees) and cycle (s), when some yaw does every task.
    pub fn best(&self) -> Option<(f64, f64)> {
        self.yaw_deg.zip(self.run.as_ref().map(|m| m.cycle_s))
    }
}

/// The best placement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BestCell {
    /// Centre in B (m).
    pub x: f64,
    /// Centre in B (m).
    pub y: f64,
    /// Yaw (degrees).
    pub yaw_deg: f64,
    /// Cycle time (s).
    pub cycle_s: f64,
}

/// `placement.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlacementReport {
    /// The robot.
    pub robot: String,
    /// The grid.
    pub grid: GridReport,
    /// Height of the robot's base in B (m), the same at every cell.
    pub z: f64,
    /// Placements (cells × yaws) tried.
    pub placements_tried: usize,
    /// Placements planned: their configurations all reachable, and their cycle's lower bound
    /// not over a cycle already found.
    pub placements_planned: usize,
    /// Placements reachable but not planned: their cycle's lower bound (each leg's slowest
    /// joint at its own limits) was over a cycle already found, so they could not have been
    /// the best.
    pub placements_pruned: usize,
    /// Every cell, row by row (x fastest).
    pub cells: Vec<PlacementCell>,
    /// The index in `cells` of the best.
    pub best_cell: Option<usize>,
    /// The best placement.
    pub best: Option<BestCell>,
    /// The scene with the robot bolted at the best placement (`best.ron`).
    pub best_scene: Option<PathBuf>,
}
