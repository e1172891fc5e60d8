//! Comparing robots in the window (the paper's "evaluation of various robotic options before
//! selection"): the candidates ticked in the plan step run the session's own tasks and curves
//! through `rpar compare` — the same verb, so the same numbers as the command line — as one job
//! with progress and cancel; the table is kept, and any candidate's planned path can be loaded
//! to play back over the camera image.
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | [`Comparison`] | resource | this plugin, on [`CompareCommand`] messages and its job's outcome |
//! | [`CompareExe`] | resource | the app (the `rpar` executable that runs the comparison) |
//!
//! A comparison starts by asking the app to save the session (`SessionCommand::Save` into
//! [`Comparison::dir`]), and runs `rpar compare DIR/session.ron --robots … --out DIR` when the
//! save's `SessionOutcome` comes. Each candidate's line on the child's stderr is its progress.
//! Cancel kills the child (its own `rpar run` children finish the candidate they are on).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use bevy::prelude::*;
use rpar_schedule::{
    AppSystems, JobKind, JobProgress, Running, SessionCommand, SessionOutcome, cancel_jobs,
    poll_jobs,
};
use serde_json::Value;

/// The `rpar` executable that runs `rpar compare` (the app's own, `std::env::current_exe`).
#[derive(Resource, Debug, Clone)]
pub struct CompareExe(pub PathBuf);

/// One candidate's row of the table (`rpar compare`'s JSON row).
#[derive(Debug, Clone, PartialEq)]
pub struct CompareRow {
    /// The robot as given.
    pub robot: String,
    /// `ok`, `incomplete`, `unreachable` or `error`.
    pub status: String,
    /// Why it is not `ok`: the first unreachable configuration, or the error.
    pub why: Option<String>,
    /// Legs found and legs.
    pub legs: (u64, u64),
    /// Cycle time (s).
    pub cycle_s: Option<f64>,
    /// Gravity effort (J).
    pub effort: Option<f64>,
    /// The peak gravity torque's largest share of its joint's limit.
    pub peak_torque_ratio: Option<f64>,
    /// Planning time (ms).
    pub planning_ms: Option<f64>,
    /// Its `rpar run` folder.
    pub folder: Option<PathBuf>,
}

impl CompareRow {
    fn of(v: &Value) -> Self {
        let text = |k: &str| v[k].as_str().map(str::to_string);
        let why = v["unreachable"]
            .as_array()
            .and_then(|u| u.first())
            .map(|u| {
                format!(
                    "{} #{}: {}",
                    u["task"].as_str().unwrap_or(""),
                    u["configuration"],
                    u["why"].as_str().unwrap_or("")
                )
            })
            .or_else(|| text("error"));
        Self {
            robot: text("robot").unwrap_or_default(),
            status: text("status").unwrap_or_default(),
            why,
            legs: (
                v["legs_found"].as_u64().unwrap_or(0),
                v["legs"].as_u64().unwrap_or(0),
            ),
            cycle_s: v["cycle_s"].as_f64(),
            effort: v["effort"].as_f64(),
            peak_torque_ratio: v["peak_torque_ratio"].as_f64(),
            planning_ms: v["planning_ms"].as_f64(),
            folder: text("folder").map(PathBuf::from),
        }
    }
}

/// A finished comparison: every candidate's row and the best (every task, shortest cycle, then
/// least effort), as `rpar compare` chose it.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareTable {
    /// One row per candidate, in the order ticked.
    pub rows: Vec<CompareRow>,
    /// The best candidate, if one does every task.
    pub best: Option<String>,
}

/// The comparison being made: the candidates ticked, the running job, the last table, and the
/// candidate whose path is loaded.
#[derive(Resource, Debug, Clone)]
pub struct Comparison {
    /// Candidate robots ticked (built-in names or robot files).
    pub ticked: Vec<String>,
    /// Where the session and the candidates' folders are written.
    pub dir: PathBuf,
    /// The entity of the running job.
    pub running: Option<Entity>,
    /// While it runs: candidates finished, candidates, seconds since the start.
    pub progress: Option<(usize, usize, f64)>,
    /// The last comparison's table, or why it failed.
    pub table: Option<Result<CompareTable, String>>,
    /// The candidate whose path is loaded for playback (`None`: the session's own robot).
    pub viewing: Option<String>,
    /// What the last command did.
    pub message: Option<Result<String, String>>,
    /// The last placement search's map, or why there is none.
    pub placement: Option<Result<PlacementMap, String>>,
    /// What runs once the session's save, which it waits for, has come.
    pending: Option<Pending>,
}

/// What runs once the session is saved.
#[derive(Debug, Clone, PartialEq)]
enum Pending {
    Compare,
    Place(PlaceSearch),
}

/// A placement search: where the one robot may stand on the bench.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaceSearch {
    /// The robot.
    pub robot: String,
    /// The rectangle of B searched, `[x0, y0, x1, y1]` (m).
    pub area: [f64; 4],
    /// Spacing of the cells (m).
    pub step: f64,
    /// Spacing of the yaws tried (degrees).
    pub yaw_step_deg: f64,
}

/// One cell of a placement map.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacementCell {
    /// Centre of the cell in B (m).
    pub x: f64,
    /// Centre of the cell in B (m).
    pub y: f64,
    /// The best yaw there (degrees) and its cycle time (s), when some yaw does every task.
    pub best: Option<(f64, f64)>,
    /// Why no yaw does, otherwise.
    pub why: Option<String>,
}

/// A placement search's result, as `rpar compare --place` wrote it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacementMap {
    /// The robot.
    pub robot: String,
    /// Spacing of the cells (m).
    pub step: f64,
    /// Height of the robot's base in B (m): where the map is drawn.
    pub z: f64,
    /// Every cell.
    pub cells: Vec<PlacementCell>,
    /// The best cell's index.
    pub best: Option<usize>,
    /// The scene with the robot bolted at the best cell (`best.ron`).
    pub best_scene: Option<PathBuf>,
}

impl Default for Comparison {
    fn default() -> Self {
        Self {
            ticked: Vec::new(),
            dir: std::env::temp_dir().join(format!("rpar-compare-{}", std::process::id())),
            running: None,
            progress: None,
            table: None,
            viewing: None,
            message: None,
            placement: None,
            pending: None,
        }
    }
}

impl Comparison {
    /// A comparison that writes into `dir`.
    pub fn in_dir(dir: PathBuf) -> Self {
        Self {
            dir,
            ..Self::default()
        }
    }

    /// The session as saved for the comparison, which [`CompareCommand::View`]`(None)` loads back.
    pub fn session_file(&self) -> PathBuf {
        self.dir.join("session.ron")
    }
}

/// What the compare panel asks.
#[derive(Message, Debug, Clone, PartialEq)]
pub enum CompareCommand {
    /// Tick or untick a candidate.
    Toggle(String),
    /// Compare the ticked candidates on the session.
    Start,
    /// Stop the running comparison.
    Cancel,
    /// Load a candidate's planned path (with its robot, CFV and tasks) to play it back, or
    /// (`None`) the session again.
    View(Option<String>),
    /// Search base placements of one robot on the bench.
    Place(PlaceSearch),
    /// Load the session with the robot bolted at the best placement found.
    UseBestPlacement,
}

/// What a job of this plugin found.
#[derive(Debug, Clone)]
pub enum Found {
    /// A comparison's table.
    Table(CompareTable),
    /// A placement search's map.
    Placement(PlacementMap),
}

/// The job's outcome, or why there is none.
#[derive(Component, Debug, Clone)]
pub struct CompareDone(pub Result<Found, String>);

/// A comparison or a placement search as a kind of job.
pub struct CompareJob;

impl JobKind for CompareJob {
    type Outcome = Result<Found, String>;
    type Context = ();
    fn write_back(entity: &mut bevy::ecs::system::EntityCommands, (): &(), outcome: Self::Outcome) {
        entity.insert(CompareDone(outcome));
    }
}

/// The plugin's systems, in `AppSystems::Jobs`.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CompareSystems;

/// Robot comparison in the window.
pub struct ComparePlugin;

impl Plugin for ComparePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Comparison>()
            .add_message::<CompareCommand>()
            .add_message::<SessionCommand>()
            .add_message::<SessionOutcome>()
            .add_observer(cancel_jobs::<CompareJob>)
            .add_systems(
                Update,
                (commands, start_after_save, poll_jobs::<CompareJob>, collect)
                    .chain()
                    .in_set(CompareSystems)
                    .in_set(AppSystems::Jobs),
            )
            .add_systems(
                Update,
                draw_placement
                    .run_if(resource_exists::<GizmoConfigStore>)
                    .in_set(CompareSystems)
                    .in_set(AppSystems::Present),
            );
    }
}

/// `rpar compare`'s own folder name for a candidate is in its row; this is the file the view
/// loads: the candidate's scene at the simulate step with its first task's path.
fn view_scene(folder: &Path) -> Result<PathBuf, String> {
    let scene = folder.join("scene.ron");
    let text = std::fs::read_to_string(&scene).map_err(|e| format!("{}: {e}", scene.display()))?;
    let mut file: rpar_scene::SceneFile =
        ron::from_str(&text).map_err(|e| format!("{}: {e}", scene.display()))?;
    let task = file
        .tasks
        .first()
        .map(|t| t.name.clone())
        .ok_or_else(|| format!("{}: no task to play back", scene.display()))?;
    let path = folder.join(format!("path_{task}.csv"));
    if !path.is_file() {
        return Err(format!("{}: no planned path", path.display()));
    }
    file.session = Some(rpar_scene::SessionSpec {
        methodology: rpar_scene::MethodologySpec::ClassI,
        step: "simulate".into(),
        brush_radius: None,
        plan_path: Some(path.display().to_string()),
    });
    let out = folder.join("view.ron");
    let text = ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default())
        .map_err(|e| format!("cannot write the view: {e}"))?;
    rpar_core::io::write_atomic(&out, text.as_bytes())
        .map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(out)
}

fn commands(
    mut reader: MessageReader<CompareCommand>,
    mut cmp: ResMut<Comparison>,
    mut session: MessageWriter<SessionCommand>,
    mut cmd: Commands,
) {
    for c in reader.read() {
        match c {
            CompareCommand::Toggle(name) => {
                if let Some(i) = cmp.ticked.iter().position(|n| n == name) {
                    cmp.ticked.remove(i);
                } else {
                    cmp.ticked.push(name.clone());
                }
            }
            CompareCommand::Start | CompareCommand::Place(_) => {
                let (pending, total) = match c {
                    CompareCommand::Place(p) => (Pending::Place(p.clone()), 0),
                    _ => (Pending::Compare, cmp.ticked.len()),
                };
                if cmp.running.is_some() || cmp.pending.is_some() {
                    cmp.message = Some(Err("a comparison is running".into()));
                } else if pending == Pending::Compare && cmp.ticked.is_empty() {
                    cmp.message = Some(Err("tick at least one robot".into()));
                } else if let Err(e) = std::fs::create_dir_all(&cmp.dir) {
                    cmp.message = Some(Err(format!("{}: {e}", cmp.dir.display())));
                } else {
                    cmp.pending = Some(pending);
                    cmp.progress = Some((0, total, 0.0));
                    cmp.message = Some(Ok("saving the session…".into()));
                    session.write(SessionCommand::Save(cmp.session_file()));
                }
            }
            CompareCommand::UseBestPlacement => {
                match cmp
                    .placement
                    .as_ref()
                    .and_then(|p| p.as_ref().ok())
                    .and_then(|p| p.best_scene.clone())
                {
                    Some(f) => {
                        session.write(SessionCommand::Load(f));
                        cmp.message = Some(Ok("the robot is bolted at the best placement".into()));
                    }
                    None => cmp.message = Some(Err("no placement does every task".into())),
                }
            }
            CompareCommand::Cancel => {
                if let Some(e) = cmp.running {
                    cmd.trigger(rpar_schedule::CancelJob { entity: e });
                }
            }
            CompareCommand::View(which) => {
                let file = match which {
                    None => Ok(cmp.session_file()),
                    Some(name) => match &cmp.table {
                        Some(Ok(t)) => t
                            .rows
                            .iter()
                            .find(|r| &r.robot == name)
                            .and_then(|r| r.folder.clone())
                            .ok_or_else(|| format!("{name} has no run folder"))
                            .and_then(|f| view_scene(&f)),
                        _ => Err("compare first".into()),
                    },
                };
                match file {
                    Ok(f) => {
                        session.write(SessionCommand::Load(f));
                        cmp.viewing.clone_from(which);
                        cmp.message = Some(Ok(match which {
                            Some(n) => format!("playing {n}'s path"),
                            None => "back to the session".into(),
                        }));
                    }
                    Err(e) => cmp.message = Some(Err(e)),
                }
            }
        }
    }
}

/// Runs `rpar compare` on the saved session, each finished candidate reported as progress;
/// stops (killing the child) when cancelled.
fn run_compare(
    exe: &Path,
    scene: &Path,
    what: &Pending,
    robots: &[String],
    out: &Path,
    control: &rpar_core::job::JobControl,
) -> Result<Found, String> {
    let mut command = Command::new(exe);
    command.arg("compare").arg(scene).arg("--out").arg(out);
    match what {
        Pending::Compare => command.arg("--robots").arg(robots.join(",")),
        Pending::Place(p) => command
            .arg("--robots")
            .arg(&p.robot)
            .arg("--place")
            .arg(format!(
                "{},{},{},{},{},{}",
                p.area[0], p.area[1], p.area[2], p.area[3], p.step, p.yaw_step_deg
            )),
    };
    let mut child = command
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let stderr = child.stderr.take();
    let reader = std::thread::spawn(move || {
        if let Some(s) = stderr {
            for line in BufReader::new(s).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        }
    });
    let mut done = 0;
    let mut last_error = String::new();
    let status = loop {
        while let Ok(line) = rx.try_recv() {
            // "rpar compare: NAME STATUS" per candidate, "rpar compare --place: N of M
            // placements" every ten placements.
            let placements = line
                .strip_prefix("rpar compare --place: ")
                .and_then(|r| r.strip_suffix(" placements"))
                .and_then(|r| r.split_once(" of "))
                .and_then(|(n, m)| Some((n.parse::<usize>().ok()?, m.parse::<usize>().ok()?)));
            let (n, total) = match (placements, line.starts_with("rpar compare: ")) {
                (Some(p), _) => p,
                (None, true) => {
                    done += 1;
                    (done, robots.len())
                }
                (None, false) => {
                    last_error = line;
                    continue;
                }
            };
            control.report(&rpar_core::job::Progress {
                iteration: n,
                best: total as f64,
                phase: "compare",
                values: Vec::new(),
            });
        }
        if control.cancelled() {
            let _ = child.kill();
            let _ = child.wait();
            return Err("cancelled".into());
        }
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(20)),
            Err(e) => return Err(e.to_string()),
        }
    };
    let _ = reader.join();
    let file = match what {
        Pending::Compare => "compare.json",
        Pending::Place(_) => "placement.json",
    };
    let json = out.join(file);
    let text = std::fs::read_to_string(&json)
        .map_err(|_| format!("rpar compare failed ({status}): {last_error}"))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))?;
    Ok(match what {
        Pending::Compare => Found::Table(CompareTable {
            rows: v["robots"]
                .as_array()
                .map(|rows| rows.iter().map(CompareRow::of).collect())
                .unwrap_or_default(),
            best: v["best"].as_str().map(str::to_string),
        }),
        Pending::Place(p) => Found::Placement(placement_map(&v, p, out)),
    })
}

/// `placement.json` as a map, drawn at the height of the best scene's mount.
fn placement_map(v: &Value, p: &PlaceSearch, out: &Path) -> PlacementMap {
    let cells: Vec<PlacementCell> = v["cells"]
        .as_array()
        .map(|cells| {
            cells
                .iter()
                .map(|c| PlacementCell {
                    x: c["x"].as_f64().unwrap_or(0.0),
                    y: c["y"].as_f64().unwrap_or(0.0),
                    best: c["yaw_deg"].as_f64().zip(c["cycle_s"].as_f64()),
                    why: c["why"].as_str().map(str::to_string),
                })
                .collect()
        })
        .unwrap_or_default();
    let b = &v["best"];
    let best = cells.iter().position(|c| {
        Some(c.x) == b["x"].as_f64() && Some(c.y) == b["y"].as_f64() && c.best.is_some()
    });
    let scene = out.join("best.ron");
    let z = std::fs::read_to_string(&scene)
        .ok()
        .and_then(|t| ron::from_str::<rpar_scene::SceneFile>(&t).ok())
        .and_then(|f| f.robot.mount.map(|m| m.xyz[2]))
        .unwrap_or(0.0);
    PlacementMap {
        robot: p.robot.clone(),
        step: p.step,
        z,
        cells,
        best,
        best_scene: scene.is_file().then_some(scene),
    }
}

fn start_after_save(
    mut outcomes: MessageReader<SessionOutcome>,
    mut cmp: ResMut<Comparison>,
    exe: Option<Res<CompareExe>>,
    mut cmd: Commands,
) {
    for SessionOutcome(result) in outcomes.read() {
        let Some(what) = cmp.pending.take() else {
            continue;
        };
        let Some(exe) = exe.as_ref() else {
            cmp.message = Some(Err("no rpar executable to run the comparison".into()));
            continue;
        };
        if let Err(e) = result {
            cmp.message = Some(Err(format!("the session could not be saved: {e}")));
            continue;
        }
        let out = match &what {
            Pending::Compare => cmp.dir.clone(),
            Pending::Place(_) => cmp.dir.join("place"),
        };
        cmp.message = Some(Ok(match &what {
            Pending::Compare => format!("comparing {}…", cmp.ticked.join(", ")),
            Pending::Place(p) => format!("searching where to bolt {}…", p.robot),
        }));
        let (exe, scene, robots) = (exe.0.clone(), cmp.session_file(), cmp.ticked.clone());
        let job = Running::<CompareJob>::start((), move |control| {
            run_compare(&exe, &scene, &what, &robots, &out, control)
        });
        cmp.running = Some(cmd.spawn(job).id());
    }
}

/// The job's progress (the candidates done) and its table, into [`Comparison`].
fn collect(
    mut cmp: ResMut<Comparison>,
    jobs: Query<(Entity, Option<&JobProgress>, Option<&CompareDone>)>,
    mut cmd: Commands,
) {
    let Some(e) = cmp.running else {
        return;
    };
    let Ok((_, progress, done)) = jobs.get(e) else {
        return;
    };
    if let Some(CompareDone(result)) = done {
        cmp.message = Some(match result {
            Ok(Found::Table(t)) => Ok(format!(
                "compared {} robots; best: {}",
                t.rows.len(),
                t.best.as_deref().unwrap_or("none does every task")
            )),
            Ok(Found::Placement(m)) => Ok(match m.best.map(|b| &m.cells[b]) {
                Some(c) => format!(
                    "{}: best at ({:.2}, {:.2}) m, yaw {:.0}°, {:.2} s",
                    m.robot,
                    c.x,
                    c.y,
                    c.best.map_or(0.0, |b| b.0),
                    c.best.map_or(0.0, |b| b.1)
                ),
                None => format!("{}: no placement does every task", m.robot),
            }),
            Err(e) => Err(e.clone()),
        });
        match result {
            Ok(Found::Table(t)) => cmp.table = Some(Ok(t.clone())),
            Ok(Found::Placement(m)) => cmp.placement = Some(Ok(m.clone())),
            // The message says why.
            Err(_) => {}
        }
        cmp.running = None;
        cmp.progress = None;
        cmd.entity(e).despawn();
    } else if let Some(p) = progress {
        let total = if p.best > 0.0 {
            p.best as usize
        } else {
            cmp.progress.map_or(0, |x| x.1)
        };
        let now = Some((p.iteration, total, p.elapsed));
        if cmp.progress != now {
            cmp.progress = now;
        }
    }
}

/// The placement map on the bench, in the AR view: each cell a square in its colour (green for
/// the shortest cycle, through yellow, to red for the longest; dark red where no yaw does every
/// task), the best outlined in white, and the best yaw as a line from its centre.
fn draw_placement(cmp: Res<Comparison>, mut gizmos: Gizmos) {
    let Some(Ok(map)) = &cmp.placement else {
        return;
    };
    let times: Vec<f64> = map
        .cells
        .iter()
        .filter_map(|c| c.best.map(|b| b.1))
        .collect();
    let (lo, hi) = times
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
            (a.min(t), b.max(t))
        });
    let half = 0.45 * map.step;
    let z = map.z + 0.002;
    let square = |x: f64, y: f64, h: f64| {
        [(-h, -h), (h, -h), (h, h), (-h, h), (-h, -h)]
            .map(|(dx, dy)| Vec3::new((x + dx) as f32, (y + dy) as f32, z as f32))
    };
    for (i, c) in map.cells.iter().enumerate() {
        let color = match c.best {
            Some((_, t)) => {
                let u = if hi > lo {
                    ((t - lo) / (hi - lo)) as f32
                } else {
                    0.0
                };
                Color::srgba((2.0 * u).min(1.0), (2.0 * (1.0 - u)).min(1.0), 0.1, 0.9)
            }
            None => Color::srgba(0.45, 0.05, 0.05, 0.7),
        };
        // The square and its fill of parallel strokes.
        gizmos.linestrip(square(c.x, c.y, half), color);
        for k in 1..6 {
            let f = -half + 2.0 * half * f64::from(k) / 6.0;
            gizmos.line(
                Vec3::new((c.x - half) as f32, (c.y + f) as f32, z as f32),
                Vec3::new((c.x + half) as f32, (c.y + f) as f32, z as f32),
                color,
            );
        }
        if map.best == Some(i) {
            gizmos.linestrip(square(c.x, c.y, 0.5 * map.step), Color::WHITE);
            if let Some((yaw, _)) = c.best {
                let (s, co) = yaw.to_radians().sin_cos();
                gizmos.line(
                    Vec3::new(c.x as f32, c.y as f32, z as f32),
                    Vec3::new((c.x + half * co) as f32, (c.y + half * s) as f32, z as f32),
                    Color::WHITE,
                );
            }
        }
    }
}
