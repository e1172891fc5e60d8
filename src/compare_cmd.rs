//! `rpar compare`: candidate robots on the user's own painted task. Each candidate stands at the
//! scene's mount (or `--mount`), its task configurations are the scene's tool poses solved again
//! for it, and it runs every Class I task and Class II curve through `rpar run` itself (a child
//! process per candidate, side by side on the cores); the table compares what they did.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use clap::Args;
use rpar_core::io::{read_path, write_atomic};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{IkError, Joints, RobotModel};
use rpar_scene::{ConfigSpec, PoseSpec, Scene, SceneFile};
use serde_json::{Value, json};

use crate::CliError;
use crate::cli::{parse_list, print_json};

/// Arguments of `rpar compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The scene whose CFV, tasks and curves the candidates run.
    pub scene: PathBuf,
    /// Candidate robots, comma separated: built-in names (`rpar robots`) or robot files (a
    /// `.urdf`, a DH or URDF-wrapping `.ron`).
    #[arg(long, value_delimiter = ',', required = true)]
    pub robots: Vec<String>,
    /// The tip link of URDF candidates (default: `tool0`, else the deepest link).
    #[arg(long)]
    pub tip: Option<String>,
    /// Where every candidate stands instead of the scene's mount: `x,y,z,yaw_deg` (m, degrees).
    #[arg(long, allow_hyphen_values = true)]
    pub mount: Option<String>,
    /// Output folder: `compare.json`, `compare.md`, `compare.png` and a `rpar run` folder per
    /// candidate.
    #[arg(long)]
    pub out: PathBuf,
    /// Candidates (or placements) run side by side (0: `RPAR_THREADS`, or one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Search base placements of the one robot given inside this rectangle of B:
    /// `x0,y0,x1,y1[,step[,yaw_step_deg]]` (m, degrees; defaults 0.1 m and 90°). Writes
    /// `placement.json`, `placement.png` and the best placement as `best.ron`.
    #[arg(long, allow_hyphen_values = true)]
    pub place: Option<String>,
}

/// A folder name for a candidate.
fn slug(name: &str) -> String {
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

/// The scene as every candidate runs it: its files absolute, its configurations as the tool
/// poses its own robot reaches (so another arm can solve them), no expectations (the table is
/// the comparison).
fn task_in_tool_poses(scene: &Scene, original: &SceneFile) -> SceneFile {
    let mut file = scene.file.rebased(&scene.dir);
    file.tasks = original.tasks.clone();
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

/// The scene for a comparison: as `rpar run` loads it, or, when its own robot cannot reach its
/// tasks (a placement search's reason to be), with its tasks set aside while the rest loads.
/// Returns the scene and the file as written.
fn load_for_comparison(path: &Path) -> Result<(Scene, SceneFile), CliError> {
    match Scene::load(path) {
        Ok(s) => {
            let f = s.file.clone();
            Ok((s, f))
        }
        Err(rpar_scene::SceneError::Invalid { field, .. }) if field.starts_with("tasks") => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| CliError::bad_input(format!("{}: {e}", path.display())))?;
            let file: SceneFile = ron::from_str(&text)
                .map_err(|e| CliError::bad_input(format!("{}: {e}", path.display())))?;
            let mut stripped = file.clone();
            stripped.tasks.clear();
            stripped.expect.clear();
            let text = ron::ser::to_string_pretty(&stripped, ron::ser::PrettyConfig::default())
                .map_err(|e| CliError::Internal(format!("cannot format the scene: {e}")))?;
            Ok((Scene::from_str(&text, path)?, file))
        }
        Err(e) => Err(e.into()),
    }
}

/// Each task's configurations solved for `robot`, each seeded by the one before (the first by
/// its home): the joints of the first IK solution inside the CFV, or why not (out of reach, no
/// branch within the limits, outside the CFV, not a tool pose).
pub(crate) fn solve_configurations(
    robot: &RobotModel,
    scene: &Scene,
    file: &SceneFile,
) -> Vec<Vec<Result<Joints, String>>> {
    let v = Validator::new(robot, &scene.cfv, &[], CheckSettings::default());
    file.tasks
        .iter()
        .map(|t| {
            let mut seed = robot.home;
            t.configurations
                .iter()
                .map(|c| {
                    let ConfigSpec::Pose { xyz, rpy_deg, .. } = c else {
                        return Err("not a tool pose".to_string());
                    };
                    let target = PoseSpec {
                        xyz: *xyz,
                        rpy_deg: *rpy_deg,
                    }
                    .pose();
                    let q = match robot.ik(&target, &seed) {
                        Err(IkError::OutOfReach { reason, shortfall }) => {
                            return Err(format!(
                                "out of reach: {reason} (short by {:.0} mm)",
                                shortfall * 1e3
                            ));
                        }
                        Err(e @ IkError::JointLimits { .. }) => {
                            return Err(format!("no IK branch within the limits: {e}"));
                        }
                        Err(e) => return Err(format!("no IK solution: {e}")),
                        Ok(sols) => match sols.first() {
                            None => return Err("no IK branch within the limits".into()),
                            Some(s) => s.q,
                        },
                    };
                    seed = q;
                    if !scene.cfv.is_empty()
                        && let Err(e) = v.check(&q)
                    {
                        return Err(format!("outside the CFV: {e}"));
                    }
                    Ok(q)
                })
                .collect()
        })
        .collect()
}

/// Whether each task configuration is reachable by `robot` inside the CFV, and why not.
fn reachability(robot: &RobotModel, scene: &Scene, file: &SceneFile) -> Vec<Value> {
    let mut out = Vec::new();
    for (t, solved) in file
        .tasks
        .iter()
        .zip(solve_configurations(robot, scene, file))
    {
        for (i, q) in solved.into_iter().enumerate() {
            let why = q.err();
            out.push(json!({
                "task": t.name,
                "configuration": i,
                "reachable": why.is_none(),
                "why": why,
            }));
        }
    }
    out
}

/// The smallest manipulability `√det(J·Jᵀ)` and CFV clearance of the end effector over a path.
fn path_margins(robot: &RobotModel, scene: &Scene, q: &[Joints]) -> (f64, Option<f64>) {
    let settings = rpar_core::cfv::ContainSettings::default();
    let mut manip = f64::INFINITY;
    let mut clearance: Option<f64> = None;
    for qi in q {
        let j = robot.jacobian(qi);
        manip = manip.min((j.clone() * j.transpose()).determinant().max(0.0).sqrt());
        if !scene.cfv.is_empty() {
            let ee = &robot.end_effector;
            let c = scene.cfv.contains_cylinder(
                &robot.end_effector_pose(qi),
                ee.radius,
                ee.length,
                &settings,
            );
            clearance = Some(clearance.map_or(c.clearance, |m: f64| m.min(c.clearance)));
        }
    }
    (manip, clearance)
}

/// The scene file with `name` as its robot (a file made absolute, `--tip` for a robot that is not
/// built in, `mount` (`x,y,z,yaw_deg`) when given, no starting joints), and that robot loaded on
/// the file's mount.
fn with_robot(
    name: &str,
    a: &CompareArgs,
    base: &SceneFile,
    mount: Option<&str>,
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
        a.tip.clone()
    };
    file.robot.start_deg = None;
    if let Some(m) = mount
        && let Ok(v) = parse_list("--mount", m, 4)
    {
        file.robot.mount = Some(PoseSpec {
            xyz: [v[0], v[1], v[2]],
            rpy_deg: [0.0, 0.0, v[3]],
        });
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

/// One candidate: loaded, checked for reach, run through `rpar run`, measured.
fn candidate(name: &str, a: &CompareArgs, scene: &Scene, base: &SceneFile) -> Value {
    let dir = a.out.join(slug(name));
    let (file, robot) = with_robot(name, a, base, a.mount.as_deref());
    let robot = match robot {
        Ok(r) => r,
        Err(e) => return json!({"robot": name, "status": "error", "error": e.to_string()}),
    };
    let reach = reachability(&robot, scene, &file);
    let reachable: Vec<bool> = reach.iter().map(|r| r["reachable"] == true).collect();
    let mut row = json!({
        "robot": name,
        "title": robot.title,
        "configurations_reachable": reachable,
        "unreachable": reach.iter().filter(|r| r["reachable"] == false).cloned().collect::<Vec<_>>(),
        "folder": dir.display().to_string(),
    });
    if reachable.iter().any(|r| !r) {
        row["status"] = json!("unreachable");
        return row;
    }
    let run = std::fs::create_dir_all(&dir)
        .map_err(|e| e.to_string())
        .and_then(|()| {
            ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default())
                .map_err(|e| e.to_string())
        })
        .and_then(|text| {
            write_atomic(&dir.join("scene.ron"), text.as_bytes()).map_err(|e| e.to_string())
        })
        .and_then(|()| run_child(&dir));
    match run {
        Ok(report) => measure(row, &report, &robot, (scene, &file), &dir),
        Err(e) => {
            row["status"] = json!("error");
            row["error"] = json!(e);
            row
        }
    }
}

/// `rpar run DIR/scene.ron --out DIR`, its report.
fn run_child(dir: &Path) -> Result<Value, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let out = Command::new(exe)
        .arg("run")
        .arg(dir.join("scene.ron"))
        .arg("--out")
        .arg(dir)
        .output()
        .map_err(|e| e.to_string())?;
    let text = std::fs::read_to_string(dir.join("report.json")).map_err(|_| {
        format!(
            "rpar run failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )
    })?;
    serde_json::from_str(&text).map_err(|e| e.to_string())
}

/// The row's numbers from the candidate's `rpar run` report and paths.
fn measure(
    mut row: Value,
    report: &Value,
    robot: &RobotModel,
    (scene, file): (&Scene, &SceneFile),
    dir: &Path,
) -> Value {
    let empty = Vec::new();
    let tasks = report["tasks"].as_array().unwrap_or(&empty);
    let curves = report["curves"].as_array().unwrap_or(&empty);
    let (mut legs, mut found, mut ms, mut cycle, mut length, mut effort) =
        (0usize, 0usize, 0.0, 0.0, 0.0, 0.0);
    let mut peak = vec![0.0f64; robot.dof()];
    let (mut manip, mut clearance) = (f64::INFINITY, None::<f64>);
    for (t, spec) in tasks.iter().zip(&file.tasks) {
        let n = spec.configurations.len().saturating_sub(1);
        legs += n;
        if t["status"] != "found" {
            continue;
        }
        found += n;
        ms += t["legs"].as_array().map_or(0.0, |l| {
            l.iter().filter_map(|x| x["planning_ms"].as_f64()).sum()
        });
        cycle += t["duration_s"].as_f64().unwrap_or(0.0);
        length += t["joint_path_length"].as_f64().unwrap_or(0.0);
        effort += t["effort"]["effort"].as_f64().unwrap_or(0.0);
        if let Some(p) = t["effort"]["peak_torque"].as_array() {
            for (k, v) in p.iter().enumerate().take(peak.len()) {
                peak[k] = peak[k].max(v.as_f64().unwrap_or(0.0).abs());
            }
        }
        let file = dir.join(format!("path_{}.csv", spec.name));
        if let Ok((_, q)) = read_path(&file) {
            let (m, c) = path_margins(robot, scene, &q);
            manip = manip.min(m);
            clearance = match (clearance, c) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
        }
    }
    let followed = curves
        .iter()
        .filter(|c| c["follow"]["status"] == "found")
        .count();
    for c in curves.iter().filter(|c| c["follow"]["status"] == "found") {
        cycle += c["follow"]["duration_s"].as_f64().unwrap_or(0.0);
    }
    let all = found == legs && followed == curves.len();
    row["status"] = json!(if all { "ok" } else { "incomplete" });
    row["legs_found"] = json!(found);
    row["legs"] = json!(legs);
    row["planning_ms"] = json!(ms);
    row["cycle_s"] = json!(cycle);
    row["joint_path_rad"] = json!(length);
    row["effort"] = json!(effort);
    row["peak_torque_nm"] = json!(peak);
    // The gravity torque's peak against each joint's torque limit, where the robot's data
    // gives one (a URDF's `<limit effort>`, a DH file's `effort_nm`).
    row["torque_limits_nm"] = json!(robot.effort_limits());
    match robot.torque_ratio(&peak) {
        Some((ratio, joint)) => {
            row["peak_torque_ratio"] = json!(ratio);
            row["peak_torque_joint"] = json!(joint + 1);
        }
        None => row["peak_torque_ratio"] = Value::Null,
    }
    row["min_manipulability"] = json!(manip.is_finite().then_some(manip));
    row["min_clearance_m"] = json!(clearance);
    row["curves_followed"] = json!(followed);
    row["curves"] = json!(curves.len());
    row
}

/// The robot that does everything with the shortest cycle, ties broken by effort.
fn best(rows: &[Value]) -> Option<String> {
    rows.iter()
        .filter(|r| r["status"] == "ok")
        .min_by(|a, b| {
            let k = |r: &Value| {
                (
                    r["cycle_s"].as_f64().unwrap_or(f64::INFINITY),
                    r["effort"].as_f64().unwrap_or(f64::INFINITY),
                )
            };
            let (ka, kb) = (k(a), k(b));
            ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        })
        .and_then(|r| r["robot"].as_str().map(str::to_string))
}

fn cell(v: &Value, digits: usize) -> String {
    v.as_f64()
        .map_or_else(|| "—".to_string(), |x| format!("{x:.digits$}"))
}

/// The table for people.
fn markdown(scene: &Path, rows: &[Value], best: Option<&str>) -> String {
    let mut s = format!(
        "# Robots compared on {}\n\n| robot | status | legs found | cycle (s) | effort (J) | peak torque / limit | joint path (rad) | planning (ms) | min manipulability | min clearance (mm) | curves followed |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        scene.display()
    );
    for r in rows {
        let why = r["unreachable"]
            .as_array()
            .and_then(|u| u.first())
            .map(|u| {
                format!(
                    ": {} #{} {}",
                    u["task"].as_str().unwrap_or(""),
                    u["configuration"],
                    u["why"].as_str().unwrap_or("")
                )
            })
            .or_else(|| r["error"].as_str().map(|e| format!(": {e}")))
            .unwrap_or_default();
        s.push_str(&format!(
            "| {} | {}{} | {}/{} | {} | {} | {} | {} | {} | {} | {} | {}/{} |\n",
            r["robot"].as_str().unwrap_or(""),
            r["status"].as_str().unwrap_or(""),
            why,
            r["legs_found"]
                .as_u64()
                .map_or("—".into(), |x| x.to_string()),
            r["legs"].as_u64().map_or("—".into(), |x| x.to_string()),
            cell(&r["cycle_s"], 2),
            cell(&r["effort"], 1),
            r["peak_torque_ratio"]
                .as_f64()
                .map_or("—".into(), |x| format!(
                    "{:.0} % (joint {})",
                    x * 100.0,
                    r["peak_torque_joint"]
                )),
            cell(&r["joint_path_rad"], 2),
            cell(&r["planning_ms"], 0),
            cell(&r["min_manipulability"], 4),
            r["min_clearance_m"]
                .as_f64()
                .map_or("—".into(), |c| format!("{:.0}", c * 1e3)),
            r["curves_followed"]
                .as_u64()
                .map_or("—".into(), |x| x.to_string()),
            r["curves"].as_u64().map_or("—".into(), |x| x.to_string()),
        ));
    }
    s.push_str(&format!(
        "\nBest (every task done, shortest cycle, then least effort): {}\n",
        best.unwrap_or("none")
    ));
    s
}

/// `--place`: the placement search of the one robot.
fn place(
    a: &CompareArgs,
    scene: &Scene,
    base: &SceneFile,
    grid: &crate::placement::Grid,
    jobs: usize,
) -> Result<(), CliError> {
    let name = a.robots[0].trim();
    let (file, robot) = with_robot(name, a, base, None);
    let robot = robot?;
    let report = crate::placement::search(&robot, name, scene, &file, grid, jobs, &a.out)?;
    print_json(&report)?;
    if report["best"].is_null() {
        return Err(CliError::no_solution(format!(
            "no placement in the rectangle lets {name} do every task (see placement.json)"
        )));
    }
    Ok(())
}

/// Runs `rpar compare`.
pub fn run(a: CompareArgs) -> Result<(), CliError> {
    if let Some(m) = &a.mount {
        parse_list("--mount", m, 4)?;
    }
    if a.robots.iter().any(|r| r.trim().is_empty()) {
        return Err(CliError::bad_input("--robots: an empty robot name"));
    }
    let grid = a
        .place
        .as_deref()
        .map(crate::placement::Grid::parse)
        .transpose()?;
    if grid.is_some() && a.robots.len() != 1 {
        return Err(CliError::bad_input(
            "--place searches the placements of one robot: give one in --robots",
        ));
    }
    let (scene, original) = load_for_comparison(&a.scene)?;
    std::fs::create_dir_all(&a.out).map_err(|e| CliError::write(&a.out, e))?;
    let base = task_in_tool_poses(&scene, &original);
    let cores = rpar_core::plan::default_threads();
    if let Some(grid) = grid {
        return place(
            &a,
            &scene,
            &base,
            &grid,
            if a.jobs == 0 { cores } else { a.jobs },
        );
    }
    let jobs = if a.jobs == 0 { cores } else { a.jobs }.clamp(1, a.robots.len().max(1));
    let rows: Mutex<Vec<Option<Value>>> = Mutex::new(vec![None; a.robots.len()]);
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(name) = a.robots.get(i) else { break };
                    let row = candidate(name.trim(), &a, &scene, &base);
                    eprintln!(
                        "rpar compare: {} {}",
                        name,
                        row["status"].as_str().unwrap_or("")
                    );
                    if let Ok(mut r) = rows.lock() {
                        r[i] = Some(row);
                    }
                }
            });
        }
    });
    let rows: Vec<Value> = rows
        .into_inner()
        .map_err(|_| CliError::Internal("a candidate's thread panicked".into()))?
        .into_iter()
        .flatten()
        .collect();
    let best = best(&rows);
    let out = json!({"scene": a.scene.display().to_string(), "robots": rows, "best": best});
    let text = serde_json::to_string_pretty(&out)?;
    write_atomic(&a.out.join("compare.json"), text.as_bytes())
        .map_err(|e| CliError::write(a.out.join("compare.json"), e))?;
    let md = markdown(&a.scene, &rows, best.as_deref());
    write_atomic(&a.out.join("compare.md"), md.as_bytes())
        .map_err(|e| CliError::write(a.out.join("compare.md"), e))?;
    let names: Vec<String> = rows
        .iter()
        .map(|r| slug(r["robot"].as_str().unwrap_or("")))
        .collect();
    let series = |key: &str| rows.iter().map(|r| r[key].as_f64()).collect::<Vec<_>>();
    let png = rpar::plot::comparison_bars(
        &format!("{} — robots compared", scene.file.title),
        &names,
        &[
            ("cycle", "s", series("cycle_s")),
            ("gravity effort", "J", series("effort")),
            (
                "peak gravity torque",
                "% of the joint's limit",
                series("peak_torque_ratio")
                    .into_iter()
                    .map(|v| v.map(|x| 100.0 * x))
                    .collect(),
            ),
            ("joint path", "rad", series("joint_path_rad")),
            ("planning", "ms", series("planning_ms")),
        ],
    )?;
    write_atomic(&a.out.join("compare.png"), &png)
        .map_err(|e| CliError::write(a.out.join("compare.png"), e))?;
    print_json(&out)?;
    if best.is_none() {
        return Err(CliError::no_solution(
            "no candidate robot does every task of the scene (see compare.md)",
        ));
    }
    Ok(())
}
