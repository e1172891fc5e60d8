//! Comparing robots in the window (the paper's "evaluation of various robotic options before
//! selection"): the candidates ticked in the plan step run the session's own tasks and curves
//! through the runner `rpar compare` uses (`rpar_run::compare`), so the same numbers as the
//! command line, as one job on the async compute pool with typed progress and cancel; the
//! table is kept, and any candidate's planned path can be loaded to play back over the camera
//! image. "Where to bolt it" runs the placement search (`rpar_run::place`) the same way.
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | [`Comparison`] | resource | this plugin, on [`CompareCommand`] messages and its job's outcome |
//!
//! A comparison starts by asking the app to save the session (`SessionCommand::Save` into
//! [`Comparison::dir`]); when the save's `SessionOutcome` comes, the job reads the saved scene
//! with the runner's reader and runs it. Its [`Tally`] is the progress (robots, or cells for a
//! placement search, and what is running); Cancel stops it at the next plan iteration, and a
//! cancelled job writes no table or map.

use std::path::PathBuf;
use std::sync::Arc;

use bevy::prelude::*;
use rpar_run::report::{CompareReport, PlacementReport};
use rpar_run::{Progress, RunError, Tally};
use rpar_schedule::{
    AppSystems, JobKind, JobProgress, Notice, Running, SessionCommand, SessionOutcome, cancel_jobs,
    poll_jobs,
};

pub use rpar_run::report::{CompareRow, PlacementCell, RowStatus};

/// A comparison's table (`compare.json`).
pub type CompareTable = CompareReport;

/// A placement search's map (`placement.json`).
pub type PlacementMap = PlacementReport;

/// A running job's progress and the seconds since it started.
#[derive(Debug, Clone, PartialEq)]
pub struct JobStatus {
    /// Done, in all, of what, and what is running.
    pub progress: Progress,
    /// Seconds since the start.
    pub elapsed: f64,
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
    /// While it runs: how far it is.
    pub progress: Option<JobStatus>,
    /// The last comparison's table (why one failed is in `message`).
    pub table: Option<CompareTable>,
    /// The candidate whose path is loaded for playback (`None`: the session's own robot).
    pub viewing: Option<String>,
    /// What the last command did.
    pub message: Option<Notice>,
    /// The last placement search's map (why one failed is in `message`).
    pub placement: Option<PlacementMap>,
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

    /// Where a placement search writes its map and `best.ron`.
    pub fn place_dir(&self) -> PathBuf {
        self.dir.join("place")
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
#[derive(Component, Debug)]
pub struct CompareDone(pub Result<Found, RunError>);

/// A comparison or a placement search as a kind of job; its context is its progress.
pub struct CompareJob;

impl JobKind for CompareJob {
    type Outcome = Result<Found, RunError>;
    type Context = Arc<Tally>;
    fn write_back(
        entity: &mut bevy::ecs::system::EntityCommands,
        _: &Arc<Tally>,
        outcome: Self::Outcome,
    ) {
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

/// The file the view loads for a candidate: its scene at the simulate step with its first
/// task's path.
fn view_scene(folder: &std::path::Path) -> Result<PathBuf, ViewError> {
    let scene = folder.join("scene.ron");
    let read = rpar_scene::Scene::load(&scene)?;
    let mut file = read.file;
    let task = file
        .tasks
        .first()
        .map(|t| t.name.clone())
        .ok_or(ViewError::NoTask(scene))?;
    let path = folder.join(format!("path_{task}.csv"));
    if !path.is_file() {
        return Err(ViewError::NoPath(path));
    }
    file.session = Some(rpar_scene::SessionSpec {
        methodology: rpar_scene::MethodologySpec::ClassI,
        step: "simulate".into(),
        brush_radius: None,
        plan_path: Some(path.display().to_string()),
    });
    let out = folder.join("view.ron");
    let text = ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default())?;
    rpar_core::io::write_atomic(&out, text.as_bytes()).map_err(|source| ViewError::Write {
        path: out.clone(),
        source,
    })?;
    Ok(out)
}

/// Why a candidate's path cannot be played.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// Nothing has been compared yet.
    #[error("compare first")]
    NotCompared,
    /// The candidate has no run folder (it did not run).
    #[error("{0} has no run folder")]
    NoFolder(String),
    /// Its scene could not be read.
    #[error(transparent)]
    Scene(#[from] rpar_scene::SceneError),
    /// Its scene has no task.
    #[error("{}: no task to play back", .0.display())]
    NoTask(PathBuf),
    /// Its task has no planned path.
    #[error("{}: no planned path", .0.display())]
    NoPath(PathBuf),
    /// The view's scene could not be written as RON.
    #[error("cannot write the view: {0}")]
    Ron(#[from] ron::Error),
    /// The view's scene could not be saved.
    #[error("{}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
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
                let pending = match c {
                    CompareCommand::Place(p) => Pending::Place(p.clone()),
                    _ => Pending::Compare,
                };
                if cmp.running.is_some() || cmp.pending.is_some() {
                    cmp.message = Some(Notice::Failed("a comparison is running".into()));
                } else if pending == Pending::Compare && cmp.ticked.is_empty() {
                    cmp.message = Some(Notice::Failed("tick at least one robot".into()));
                } else if let Err(e) = std::fs::create_dir_all(&cmp.dir) {
                    cmp.message = Some(Notice::Failed(format!("{}: {e}", cmp.dir.display())));
                } else {
                    cmp.pending = Some(pending);
                    cmp.message = Some(Notice::Done("saving the session…".into()));
                    session.write(SessionCommand::Save(cmp.session_file()));
                }
            }
            CompareCommand::UseBestPlacement => {
                match cmp.placement.as_ref().and_then(|p| p.best_scene.clone()) {
                    Some(f) => {
                        session.write(SessionCommand::Load(f));
                        cmp.message = Some(Notice::Done(
                            "the robot is bolted at the best placement".into(),
                        ));
                    }
                    None => {
                        cmp.message = Some(Notice::Failed("no placement does every task".into()));
                    }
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
                        Some(t) => t
                            .robots
                            .iter()
                            .find(|r| &r.robot == name)
                            .and_then(|r| r.folder.clone())
                            .ok_or_else(|| ViewError::NoFolder(name.clone()))
                            .and_then(|f| view_scene(&f)),
                        None => Err(ViewError::NotCompared),
                    },
                };
                match file {
                    Ok(f) => {
                        session.write(SessionCommand::Load(f));
                        cmp.viewing.clone_from(which);
                        cmp.message = Some(Notice::Done(match which {
                            Some(n) => format!("playing {n}'s path"),
                            None => "back to the session".into(),
                        }));
                    }
                    Err(e) => cmp.message = Some(Notice::failed(e)),
                }
            }
        }
    }
}

/// The comparison or placement search of the saved session, in this process.
fn run_job(
    scene_file: &std::path::Path,
    what: &Pending,
    robots: &[String],
    out: PathBuf,
    tally: &Tally,
    control: &rpar_core::job::JobControl,
) -> Result<Found, RunError> {
    let scene = rpar_run::compare::read_scene(scene_file)?;
    let name = scene_file.display().to_string();
    match what {
        Pending::Compare => {
            let spec = rpar_run::compare::CompareSpec {
                robots: robots.to_vec(),
                tip: None,
                mount: None,
                out,
            };
            rpar_run::compare::compare(&name, &scene, &spec, tally, control).map(Found::Table)
        }
        Pending::Place(p) => {
            let grid = rpar_run::place::Grid {
                x0: p.area[0].min(p.area[2]),
                y0: p.area[1].min(p.area[3]),
                x1: p.area[0].max(p.area[2]),
                y1: p.area[1].max(p.area[3]),
                step: p.step,
                yaw_step: p.yaw_step_deg,
            };
            let base = rpar_run::compare::task_in_tool_poses(&scene);
            let (file, robot) = rpar_run::compare::with_robot(&p.robot, None, &base, None);
            let robot = robot?;
            rpar_run::place::search(&robot, &p.robot, &scene, &file, &grid, &out, tally, control)
                .map(Found::Placement)
        }
    }
}

fn start_after_save(
    mut outcomes: MessageReader<SessionOutcome>,
    mut cmp: ResMut<Comparison>,
    mut cmd: Commands,
) {
    for SessionOutcome(result) in outcomes.read() {
        let Some(what) = cmp.pending.take() else {
            continue;
        };
        if let Notice::Failed(e) = result {
            cmp.message = Some(Notice::Failed(format!(
                "the session could not be saved: {e}"
            )));
            continue;
        }
        let out = match &what {
            Pending::Compare => cmp.dir.clone(),
            Pending::Place(_) => cmp.place_dir(),
        };
        cmp.message = Some(Notice::Done(match &what {
            Pending::Compare => format!("comparing {}…", cmp.ticked.join(", ")),
            Pending::Place(p) => format!("searching where to bolt {}…", p.robot),
        }));
        let (scene, robots) = (cmp.session_file(), cmp.ticked.clone());
        let tally = Arc::new(Tally::default());
        let watched = tally.clone();
        let job = Running::<CompareJob>::start(tally, move |control| {
            run_job(&scene, &what, &robots, out, &watched, control)
        });
        cmp.progress = None;
        cmp.running = Some(cmd.spawn(job).id());
    }
}

/// The job's progress (its tally) and its outcome, into [`Comparison`].
fn collect(
    mut cmp: ResMut<Comparison>,
    jobs: Query<(
        Option<&Running<CompareJob>>,
        Option<&JobProgress>,
        Option<&CompareDone>,
    )>,
    mut cmd: Commands,
) {
    let Some(e) = cmp.running else {
        return;
    };
    let Ok((running, progress, done)) = jobs.get(e) else {
        return;
    };
    if let Some(CompareDone(result)) = done {
        cmp.message = Some(match result {
            Ok(Found::Table(t)) => Notice::Done(format!(
                "compared {} robots; best: {}",
                t.robots.len(),
                t.best.as_deref().unwrap_or("none does every task")
            )),
            Ok(Found::Placement(m)) => Notice::Done(match m.best {
                Some(b) => format!(
                    "{}: best at ({:.2}, {:.2}) m, yaw {:.0}°, {:.2} s",
                    m.robot, b.x, b.y, b.yaw_deg, b.cycle_s
                ),
                None => format!("{}: no placement does every task", m.robot),
            }),
            Err(e) => Notice::failed(e),
        });
        match result {
            Ok(Found::Table(t)) => cmp.table = Some(t.clone()),
            Ok(Found::Placement(m)) => cmp.placement = Some(m.clone()),
            // The message says why.
            Err(_) => {}
        }
        cmp.running = None;
        cmp.progress = None;
        cmd.entity(e).despawn();
    } else if let Some(r) = running {
        let now = Some(JobStatus {
            progress: r.context().snapshot(),
            elapsed: progress.map_or(0.0, |p| p.elapsed),
        });
        if cmp.progress != now {
            cmp.progress = now;
        }
    }
}

/// The placement map on the bench, in the AR view: each cell a square in its colour (green for
/// the shortest cycle, through yellow, to red for the longest; dark red where no yaw does every
/// task, grey where every yaw that might was pruned), the best outlined in white, and the best
/// yaw as a line from its centre.
fn draw_placement(cmp: Res<Comparison>, mut gizmos: Gizmos) {
    let Some(map) = &cmp.placement else {
        return;
    };
    let times: Vec<f64> = map
        .cells
        .iter()
        .filter_map(|c| c.best().map(|b| b.1))
        .collect();
    let (lo, hi) = times
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
            (a.min(t), b.max(t))
        });
    let step = map.grid.step;
    let half = 0.45 * step;
    let z = map.z + 0.002;
    let square = |x: f64, y: f64, h: f64| {
        [(-h, -h), (h, -h), (h, h), (-h, h), (-h, -h)]
            .map(|(dx, dy)| Vec3::new((x + dx) as f32, (y + dy) as f32, z as f32))
    };
    for (i, c) in map.cells.iter().enumerate() {
        let color = match c.best() {
            Some((_, t)) => {
                let u = if hi > lo {
                    ((t - lo) / (hi - lo)) as f32
                } else {
                    0.0
                };
                Color::srgba((2.0 * u).min(1.0), (2.0 * (1.0 - u)).min(1.0), 0.1, 0.9)
            }
            // Every yaw pruned: it cannot beat the best (grey), or no yaw does every task.
            None if c.cycle_at_least_s.is_some() => Color::srgba(0.5, 0.5, 0.5, 0.7),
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
        if map.best_cell == Some(i) {
            gizmos.linestrip(square(c.x, c.y, 0.5 * step), Color::WHITE);
            if let Some((yaw, _)) = c.best() {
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
