//! Candidate robots on the user's own painted task. Each candidate stands at the scene's mount
//! (or the one given), its task configurations are the scene's tool poses solved again for it,
//! and it runs every Class I task and Class II curve as `rpar run` runs a scene: its scene is
//! written into its folder and read back by the one scene reader, run, and its files and report
//! written there. Candidates run side by side on the pool; each curve is learned once, for all
//! of them (learning does not depend on the robot).

use std::path::{Path, PathBuf};

use rpar_core::job::JobControl;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{IkError, Joints, RobotModel};
use rpar_scene::{ConfigSpec, PoseSpec, ReadOptions, Scene, SceneError, SceneFile, TaskSpec};

use crate::report::{CompareReport, CompareRow, Measures, RowStatus, Unreachable};
use crate::run::{Learning, Runs, cancelled, learn_curves, run_with, write_run};
use crate::{RunError, Tally, Unit};

/// Reads a scene to compare robots on or to place one: as `rpar run` reads it, but with its
/// tasks as written, not solved for its own robot (which may not reach them: the reason to
/// search placements).
pub fn read_scene(path: &Path) -> Result<Scene, SceneError> {
    Scene::load_with(
        path,
        ReadOptions {
            resolve_tasks: false,
        },
    )
}

/// Why a robot cannot take a task configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Unreach {
    /// The tool pose is out of the arm's reach.
    #[error("out of reach: {reason} (short by {shortfall_mm:.0} mm)")]
    OutOfReach {
        /// Which constraint fails.
        reason: &'static str,
        /// By how much (mm).
        shortfall_mm: f64,
    },
    /// Every closed-form branch is past a joint limit.
    #[error("no IK branch within the limits{}", .0.as_ref().map_or_else(String::new, |e| format!(": {e}")))]
    Limits(Option<IkError>),
    /// IK failed otherwise.
    #[error("no IK solution: {0}")]
    Ik(IkError),
    /// Reached, but the end effector leaves the CFV there.
    #[error("outside the CFV: {0}")]
    OutsideCfv(String),
    /// The configuration is given as joints of another robot, not as a tool pose.
    #[error("not a tool pose")]
    NotAPose,
}

/// Each task's configurations solved for `robot`, each seeded by the one before (the first by
/// its home): the joints of the first IK solution inside `cfv`, or why not. As the scene reader
/// solves them, with the CFV checked too.
pub fn solve_configurations(
    robot: &RobotModel,
    cfv: &rpar_core::cfv::Cfv,
    tasks: &[TaskSpec],
) -> Vec<Vec<Result<Joints, Unreach>>> {
    let v = Validator::new(robot, cfv, &[], CheckSettings::default());
    tasks
        .iter()
        .map(|t| {
            let mut seed = robot.home;
            t.configurations
                .iter()
                .map(|c| {
                    let ConfigSpec::Pose { xyz, rpy_deg, .. } = c else {
                        return Err(Unreach::NotAPose);
                    };
                    let target = PoseSpec {
                        xyz: *xyz,
                        rpy_deg: *rpy_deg,
                    }
                    .pose();
                    let q = match robot.ik(&target, &seed) {
                        Err(IkError::OutOfReach { reason, shortfall }) => {
                            return Err(Unreach::OutOfReach {
                                reason,
                                shortfall_mm: shortfall * 1e3,
                            });
                        }
                        Err(e @ IkError::JointLimits { .. }) => {
                            return Err(Unreach::Limits(Some(e)));
                        }
                        Err(e) => return Err(Unreach::Ik(e)),
                        Ok(sols) => match sols.first() {
                            None => return Err(Unreach::Limits(None)),
                            Some(s) => s.q,
                        },
                    };
                    seed = q;
                    if !cfv.is_empty()
                        && let Err(e) = v.check(&q)
                    {
                        return Err(Unreach::OutsideCfv(e.to_string()));
                    }
                    Ok(q)
                })
                .collect()
        })
        .collect()
}

/// The configurations `solved` (by [`solve_configurations`]) could not reach, each named.
fn unreachable(tasks: &[TaskSpec], solved: &[Vec<Result<Joints, Unreach>>]) -> Vec<Unreachable> {
    tasks
        .iter()
        .zip(solved)
        .flat_map(|(t, qs)| {
            qs.iter().enumerate().filter_map(move |(i, q)| {
                q.as_ref().err().map(|why| Unreachable {
                    task: t.name.clone(),
                    configuration: i,
                    reachable: false,
                    why: why.to_string(),
                })
            })
        })
        .collect()
}

/// The scene's tasks with their configurations solved for `robot`, or the unreachable ones.
pub fn reach(
    robot: &RobotModel,
    cfv: &rpar_core::cfv::Cfv,
    tasks: &[TaskSpec],
) -> Result<Vec<(TaskSpec, Vec<Joints>)>, Vec<Unreachable>> {
    let solved = solve_configurations(robot, cfv, tasks);
    let missing = unreachable(tasks, &solved);
    if !missing.is_empty() {
        return Err(missing);
    }
    Ok(tasks
        .iter()
        .zip(solved)
        .map(|(t, qs)| (t.clone(), qs.into_iter().flatten().collect()))
        .collect())
}

/// The scene as every candidate runs it: its files absolute, its configurations as the tool
/// poses its own robot reaches (so another arm can solve them), no expectations (the table is
/// the comparison), no session or registration.
pub fn task_in_tool_poses(scene: &Scene) -> SceneFile {
    let mut file = scene.file.rebased(&scene.dir);
    for spec in &mut file.tasks {
        for c in &mut spec.configurations {
            if let ConfigSpec::Joints(d) = c
                && d.len() == scene.robot.dof()
            {
                let q = Joints::from_fn(d.len(), |i| d[i].to_radians());
                let p = PoseSpec::from_pose(&scene.robot.fk(&q));
                *c = ConfigSpec::Pose {
                    xyz: p.xyz,
                    rpy_deg: p.rpy_deg,
                    branch: None,
                };
            }
        }
    }
    file.expect.clear();
    file.session = None;
    file.registration = None;
    file
}

/// The scene file with `name` as its robot (a file made absolute, `tip` for a robot that is not
/// built in, `mount` when given, no starting joints), and that robot loaded on the file's mount.
pub fn with_robot(
    name: &str,
    tip: Option<&str>,
    base: &SceneFile,
    mount: Option<PoseSpec>,
) -> (SceneFile, Result<RobotModel, rpar_core::RobotError>) {
    let mut file = base.clone();
    file.robot.name = if Path::new(name).is_file() {
        rpar_scene::absolute(Path::new("."), name)
    } else {
        name.to_string()
    };
    file.robot.tip = if rpar_core::robot::is_builtin(name) {
        None
    } else {
        tip.map(str::to_string)
    };
    file.robot.start_deg = None;
    if mount.is_some() {
        file.robot.mount = mount;
    }
    let mut opts = rpar_core::robot::urdf::LoadOptions::from_env();
    opts.tip = file.robot.tip.clone();
    let robot = RobotModel::load_with(&file.robot.name, &opts).map(|mut r| {
        if let Some(m) = &file.robot.mount {
            r.mount = m.pose();
        }
        r
    });
    (file, robot)
}

/// A folder name for a candidate.
pub fn slug(name: &str) -> String {
    let stem = Path::new(name)
        .file_stem()
        .map_or_else(|| name.to_string(), |s| s.to_string_lossy().into_owned());
    stem.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// What to compare.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareSpec {
    /// Candidate robots: built-in names or robot files.
    pub robots: Vec<String>,
    /// The tip link of URDF candidates.
    pub tip: Option<String>,
    /// Where every candidate stands instead of the scene's mount.
    pub mount: Option<PoseSpec>,
    /// The output folder: `compare.json`, `compare.md`, `compare.png` and a run folder per
    /// candidate.
    pub out: PathBuf,
}

/// Writes `scene.ron` into `dir` and reads it back as `rpar run` would.
fn candidate_scene(dir: &Path, file: &SceneFile) -> Result<Scene, RunError> {
    std::fs::create_dir_all(dir).map_err(|source| RunError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let text = ron::ser::to_string_pretty(file, ron::ser::PrettyConfig::default())?;
    let path = dir.join("scene.ron");
    rpar_core::io::write_atomic(&path, text.as_bytes()).map_err(|source| RunError::Write {
        path: path.clone(),
        source,
    })?;
    Ok(Scene::from_str(&text, &path)?)
}

/// One candidate: loaded, checked for reach, run, its folder written, measured.
fn candidate(
    name: &str,
    spec: &CompareSpec,
    scene: &Scene,
    base: &SceneFile,
    learned: &[Learning],
    control: &JobControl,
) -> Result<CompareRow, RunError> {
    let dir = spec.out.join(slug(name));
    let (file, robot) = with_robot(name, spec.tip.as_deref(), base, spec.mount);
    let mut row = CompareRow {
        robot: name.to_string(),
        status: RowStatus::Error,
        error: None,
        title: None,
        configurations_reachable: Vec::new(),
        unreachable: Vec::new(),
        folder: None,
        run: None,
    };
    let robot = match robot {
        Ok(r) => r,
        Err(e) => {
            row.error = Some(e.to_string());
            return Ok(row);
        }
    };
    row.title = Some(robot.title.clone());
    row.folder = Some(dir.clone());
    let solved = solve_configurations(&robot, &scene.cfv, &file.tasks);
    row.configurations_reachable = solved.iter().flatten().map(Result::is_ok).collect();
    row.unreachable = unreachable(&file.tasks, &solved);
    if !row.unreachable.is_empty() {
        row.status = RowStatus::Unreachable;
        return Ok(row);
    }
    let started = std::time::Instant::now();
    let own = match candidate_scene(&dir, &file) {
        Ok(s) => s,
        Err(e) => {
            row.error = Some(e.to_string());
            return Ok(row);
        }
    };
    let runs: Runs = run_with(
        &own.robot,
        &own.cfv,
        &own.tasks,
        &own.curves,
        learned,
        control,
    );
    if cancelled(&runs) || control.cancelled() {
        return Err(RunError::Cancelled);
    }
    let name_in_report = dir.join("scene.ron").display().to_string();
    write_run(&dir, &name_in_report, &own, &runs, started)?;
    let m = Measures::of(&runs, &own.cfv);
    row.status = if m.complete() {
        RowStatus::Ok
    } else {
        RowStatus::Incomplete
    };
    row.run = Some(m);
    Ok(row)
}

/// Compares the candidates of `spec` on `scene` (read by [`read_scene`]; `scene_name` is how the
/// user named it), side by side on the current pool; writes `compare.json`, `compare.md` and
/// `compare.png` into `spec.out` once every candidate is done. Cancelled, it stops within a
/// plan iteration and writes no table.
pub fn compare(
    scene_name: &str,
    scene: &Scene,
    spec: &CompareSpec,
    tally: &Tally,
    control: &JobControl,
) -> Result<CompareReport, RunError> {
    use rayon::prelude::*;
    std::fs::create_dir_all(&spec.out).map_err(|source| RunError::Write {
        path: spec.out.clone(),
        source,
    })?;
    tally.begin(Unit::Robots, spec.robots.len());
    let base = task_in_tool_poses(scene);
    let learned = learn_curves(&scene.curves, control);
    let rows: Vec<CompareRow> = spec
        .robots
        .par_iter()
        .map(|name| {
            let name = name.trim();
            if control.cancelled() {
                return Err(RunError::Cancelled);
            }
            tally.start(name);
            let row = candidate(name, spec, scene, &base, &learned, control);
            let status = match &row {
                Ok(r) => r.status.as_str(),
                Err(_) => "error",
            };
            tally.finish(name, status);
            row
        })
        .collect::<Result<_, _>>()?;
    if control.cancelled() {
        return Err(RunError::Cancelled);
    }
    let report = CompareReport {
        scene: scene_name.to_string(),
        best: CompareReport::best_of(&rows),
        robots: rows,
    };
    write_table(&spec.out, &scene.file.title, &report)?;
    Ok(report)
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".to_string(), |x| format!("{x:.digits$}"))
}

/// The table for people.
pub fn markdown(report: &CompareReport) -> String {
    let mut s = format!(
        "# Robots compared on {}\n\n| robot | status | legs found | cycle (s) | effort (J) | peak torque / limit | joint path (rad) | planning (ms) | min manipulability | min clearance (mm) | curves followed |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        report.scene
    );
    for r in &report.robots {
        let why = r.why().map(|w| format!(": {w}")).unwrap_or_default();
        let m = r.run.as_ref();
        let count = |f: fn(&Measures) -> usize| m.map_or("—".into(), |m| f(m).to_string());
        s.push_str(&format!(
            "| {} | {}{} | {}/{} | {} | {} | {} | {} | {} | {} | {} | {}/{} |\n",
            r.robot,
            r.status.as_str(),
            why,
            count(|m| m.legs_found),
            count(|m| m.legs),
            cell(m.map(|m| m.cycle_s), 2),
            cell(m.map(|m| m.effort), 1),
            m.and_then(|m| m.peak_torque_ratio.zip(m.peak_torque_joint))
                .map_or("—".into(), |(x, j)| format!(
                    "{:.0} % (joint {j})",
                    x * 100.0
                )),
            cell(m.map(|m| m.joint_path_rad), 2),
            cell(m.map(|m| m.planning_ms), 0),
            cell(m.and_then(|m| m.min_manipulability), 4),
            m.and_then(|m| m.min_clearance_m)
                .map_or("—".into(), |c| format!("{:.0}", c * 1e3)),
            count(|m| m.curves_followed),
            count(|m| m.curves),
        ));
    }
    s.push_str(&format!(
        "\nBest (every task done, shortest cycle, then least effort): {}\n",
        report.best.as_deref().unwrap_or("none")
    ));
    s
}

/// `compare.json`, `compare.md` and `compare.png`.
fn write_table(out: &Path, title: &str, report: &CompareReport) -> Result<(), RunError> {
    let write = |f: &str, bytes: &[u8]| {
        let path = out.join(f);
        rpar_core::io::write_atomic(&path, bytes).map_err(|source| RunError::Write { path, source })
    };
    write(
        "compare.json",
        serde_json::to_string_pretty(report)?.as_bytes(),
    )?;
    write("compare.md", markdown(report).as_bytes())?;
    let rows = &report.robots;
    let names: Vec<String> = rows.iter().map(|r| slug(&r.robot)).collect();
    let series = |f: fn(&Measures) -> Option<f64>| {
        rows.iter()
            .map(|r| r.run.as_ref().and_then(f))
            .collect::<Vec<_>>()
    };
    let png = crate::plot::comparison_bars(
        &format!("{title} — robots compared"),
        &names,
        &[
            ("cycle", "s", series(|m| Some(m.cycle_s))),
            ("gravity effort", "J", series(|m| Some(m.effort))),
            (
                "peak gravity torque",
                "% of the joint's limit",
                series(|m| m.peak_torque_ratio.map(|x| 100.0 * x)),
            ),
            ("joint path", "rad", series(|m| Some(m.joint_path_rad))),
            ("planning", "ms", series(|m| Some(m.planning_ms))),
        ],
    )?;
    write("compare.png", &png)
}
