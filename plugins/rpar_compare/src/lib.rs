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
    /// The entity of the running job, or of the session save it waits for.
    pub running: Option<Entity>,
    /// Waiting for the session's save before starting.
    pub saving: bool,
    /// While it runs: candidates finished, candidates, seconds since the start.
    pub progress: Option<(usize, usize, f64)>,
    /// The last comparison's table, or why it failed.
    pub table: Option<Result<CompareTable, String>>,
    /// The candidate whose path is loaded for playback (`None`: the session's own robot).
    pub viewing: Option<String>,
    /// What the last command did.
    pub message: Option<Result<String, String>>,
}

impl Default for Comparison {
    fn default() -> Self {
        Self {
            ticked: Vec::new(),
            dir: std::env::temp_dir().join(format!("rpar-compare-{}", std::process::id())),
            running: None,
            saving: false,
            progress: None,
            table: None,
            viewing: None,
            message: None,
        }
    }
}

impl Comparison {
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
}

/// The comparison job's outcome: the table, or why there is none.
#[derive(Component, Debug, Clone)]
pub struct CompareDone(pub Result<CompareTable, String>);

/// The comparison as a kind of job.
pub struct CompareJob;

impl JobKind for CompareJob {
    type Outcome = Result<CompareTable, String>;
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
            CompareCommand::Start => {
                if cmp.running.is_some() || cmp.saving {
                    cmp.message = Some(Err("a comparison is running".into()));
                } else if cmp.ticked.is_empty() {
                    cmp.message = Some(Err("tick at least one robot".into()));
                } else if let Err(e) = std::fs::create_dir_all(&cmp.dir) {
                    cmp.message = Some(Err(format!("{}: {e}", cmp.dir.display())));
                } else {
                    cmp.saving = true;
                    cmp.progress = Some((0, cmp.ticked.len(), 0.0));
                    cmp.message = Some(Ok("saving the session…".into()));
                    session.write(SessionCommand::Save(cmp.session_file()));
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
    robots: &[String],
    out: &Path,
    control: &rpar_core::job::JobControl,
) -> Result<CompareTable, String> {
    let mut child = Command::new(exe)
        .arg("compare")
        .arg(scene)
        .arg("--robots")
        .arg(robots.join(","))
        .arg("--out")
        .arg(out)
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
            match line.strip_prefix("rpar compare: ") {
                Some(_) => {
                    done += 1;
                    control.report(&rpar_core::job::Progress {
                        iteration: done,
                        best: robots.len() as f64,
                        phase: "compare",
                        values: Vec::new(),
                    });
                }
                None => last_error = line,
            }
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
    let json = out.join("compare.json");
    let text = std::fs::read_to_string(&json)
        .map_err(|_| format!("rpar compare failed ({status}): {last_error}"))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))?;
    Ok(CompareTable {
        rows: v["robots"]
            .as_array()
            .map(|rows| rows.iter().map(CompareRow::of).collect())
            .unwrap_or_default(),
        best: v["best"].as_str().map(str::to_string),
    })
}

fn start_after_save(
    mut outcomes: MessageReader<SessionOutcome>,
    mut cmp: ResMut<Comparison>,
    exe: Option<Res<CompareExe>>,
    mut cmd: Commands,
) {
    for SessionOutcome(result) in outcomes.read() {
        if !cmp.saving {
            continue;
        }
        cmp.saving = false;
        let Some(exe) = exe.as_ref() else {
            cmp.message = Some(Err("no rpar executable to run the comparison".into()));
            continue;
        };
        if let Err(e) = result {
            cmp.message = Some(Err(format!("the session could not be saved: {e}")));
            continue;
        }
        let (exe, scene, robots, out) = (
            exe.0.clone(),
            cmp.session_file(),
            cmp.ticked.clone(),
            cmp.dir.clone(),
        );
        let job = Running::<CompareJob>::start((), move |control| {
            run_compare(&exe, &scene, &robots, &out, control)
        });
        cmp.running = Some(cmd.spawn(job).id());
        cmp.message = Some(Ok(format!("comparing {}…", cmp.ticked.join(", "))));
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
            Ok(t) => Ok(format!(
                "compared {} robots; best: {}",
                t.rows.len(),
                t.best.as_deref().unwrap_or("none does every task")
            )),
            Err(e) => Err(e.clone()),
        });
        cmp.table = Some(result.clone());
        cmp.running = None;
        cmp.progress = None;
        cmd.entity(e).despawn();
    } else if let Some(p) = progress {
        let now = Some((p.iteration, cmp.ticked.len(), p.elapsed));
        if cmp.progress != now {
            cmp.progress = now;
        }
    }
}
