//! Where to bolt the robot: a grid of base placements (x, y and yaw on the bench, in B) is
//! searched. Each placement is first checked cheaply (every task configuration's tool pose has
//! an IK solution inside the CFV); only those that pass are run, as a comparison runs a
//! candidate (its tasks planned, its curves followed; the curves learned once for all), and
//! measured ([`Measures`]). The score is the cycle time; the best placement is written as a
//! scene that `rpar run` runs to the same cycle. A yaw whose cycle cannot beat (by a lower
//! bound) the cell's best so far, or the best of a first round over the grid, is not planned,
//! which leaves the grid's best placement as planning every yaw would (`CellSearch`).

use std::path::Path;

use rpar_core::curve::CurveError;
use rpar_core::follow::FollowError;
use rpar_core::job::JobControl;
use rpar_core::plan::PlanError;
use rpar_core::plan::min_duration;
use rpar_core::pose::from_xyz_rpy;
use rpar_core::{Joints, RobotModel};
use rpar_scene::{PoseSpec, Scene, SceneFile, TaskSpec};

use crate::compare::reach;
use crate::plot::Heat;
use crate::report::{BestCell, GridReport, Measures, PlacementCell, PlacementReport, Unreachable};
use crate::run::{Learning, cancelled, learn_curves, run_with};
use crate::{RunError, Tally, Unit};

/// The grid: a rectangle of B, its step (m) and the yaw step (degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Corners of the rectangle (m).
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
    pub yaw_step: f64,
}

/// A grid that cannot be searched: the text given and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--place \"{text}\": {expected}")]
pub struct GridError {
    /// The text given.
    pub text: String,
    /// What is wrong and what was expected.
    pub expected: String,
}

/// The most placements (cells × yaws) one search tries.
pub const MAX_PLACEMENTS: usize = 20_000;

impl Grid {
    /// `x0,y0,x1,y1[,step[,yaw_step_deg]]` (defaults 0.1 m and 90°).
    pub fn parse(text: &str) -> Result<Self, GridError> {
        let bad = |expected: String| GridError {
            text: text.to_string(),
            expected,
        };
        let v: Result<Vec<f64>, _> = text.split(',').map(|s| s.trim().parse::<f64>()).collect();
        let v = v.map_err(|e| bad(e.to_string()))?;
        if !(4..=6).contains(&v.len()) || v.iter().any(|x| !x.is_finite()) {
            return Err(bad(
                "expected x0,y0,x1,y1[,step[,yaw_step_deg]] as finite numbers".into(),
            ));
        }
        let g = Self {
            x0: v[0].min(v[2]),
            y0: v[1].min(v[3]),
            x1: v[0].max(v[2]),
            y1: v[1].max(v[3]),
            step: v.get(4).copied().unwrap_or(0.1),
            yaw_step: v.get(5).copied().unwrap_or(90.0),
        };
        if g.step <= 0.0 || g.yaw_step <= 0.0 || g.yaw_step > 360.0 {
            return Err(bad(
                "the step must be positive and the yaw step in (0, 360]°".into(),
            ));
        }
        if g.cells().len() * g.yaws().len() > MAX_PLACEMENTS {
            return Err(bad("more than 20,000 placements; use a larger step".into()));
        }
        Ok(g)
    }

    /// The values from `a` to `b` every `step`.
    pub fn axis(a: f64, b: f64, step: f64) -> Vec<f64> {
        let n = ((b - a) / step + 1e-9).floor() as usize;
        (0..=n).map(|i| a + step * i as f64).collect()
    }

    /// Cell centres, row by row (x fastest).
    pub fn cells(&self) -> Vec<(f64, f64)> {
        let xs = Self::axis(self.x0, self.x1, self.step);
        Self::axis(self.y0, self.y1, self.step)
            .into_iter()
            .flat_map(|y| xs.iter().map(move |&x| (x, y)))
            .collect()
    }

    /// Yaws (degrees) from 0.
    pub fn yaws(&self) -> Vec<f64> {
        let n = (360.0 / self.yaw_step - 1e-9).ceil().max(1.0) as usize;
        (0..n).map(|i| self.yaw_step * i as f64).collect()
    }
}

/// Why a placement does not do every task.
#[derive(Clone, Debug, thiserror::Error)]
pub enum CellFailure {
    /// A configuration is out of the robot's reach there.
    #[error("{} #{}: {}", .0.task, .0.configuration, .0.why)]
    Unreachable(Unreachable),
    /// A task's leg has no path.
    #[error("{task} leg {}: {error}", leg + 1)]
    NoPath {
        /// The task.
        task: String,
        /// The leg (0-based).
        leg: usize,
        /// Why.
        error: Box<PlanError>,
    },
    /// A curve could not be learned.
    #[error("{curve}: learning: {error}")]
    Learning {
        /// The curve.
        curve: String,
        /// Why.
        error: CurveError,
    },
    /// A learned curve could not be followed.
    #[error("{curve}: following: {error}")]
    Following {
        /// The curve.
        curve: String,
        /// Why.
        error: FollowError,
    },
}

/// A placement's tasks with their configurations solved, or why one is out of reach.
type Reached = Result<Vec<(TaskSpec, Vec<Joints>)>, Unreachable>;

/// The tasks' configurations solved for `robot` at its placement (the first unreachable one
/// otherwise).
fn reach_all(robot: &RobotModel, scene: &Scene, file: &SceneFile) -> Reached {
    reach(robot, &scene.cfv, &file.tasks).map_err(|mut u| u.swap_remove(0))
}

/// A lower bound on the cycle of `tasks` (s): each leg's [`min_duration`] at its task's speed,
/// summed. A followed curve only adds to a cycle, so no placement does the tasks faster.
fn cycle_bound(robot: &RobotModel, tasks: &[(TaskSpec, Vec<Joints>)]) -> f64 {
    tasks
        .iter()
        .flat_map(|(spec, qs)| {
            qs.windows(2)
                .map(|w| min_duration(robot, &w[0], &w[1], spec.settings.speed))
        })
        .sum()
}

/// One reachable placement's outcome: its measures when it does every task, or why not.
fn evaluate(
    robot: &RobotModel,
    scene: &Scene,
    tasks: &[(TaskSpec, Vec<Joints>)],
    learned: &[Learning],
    control: &JobControl,
) -> Result<Result<Measures, CellFailure>, RunError> {
    let runs = run_with(robot, &scene.cfv, tasks, &scene.curves, learned, control);
    if cancelled(&runs) || control.cancelled() {
        return Err(RunError::Cancelled);
    }
    let failure = runs
        .tasks
        .iter()
        .find_map(|(spec, _, p)| {
            p.as_ref().err().map(|(leg, e)| CellFailure::NoPath {
                task: spec.name.clone(),
                leg: *leg,
                error: e.clone(),
            })
        })
        .or_else(|| {
            runs.curves
                .iter()
                .find_map(|c| match (&c.learned, &c.follow) {
                    (Err(e), _) => Some(CellFailure::Learning {
                        curve: c.name.clone(),
                        error: e.clone(),
                    }),
                    (Ok(_), Some(Err(e))) => Some(CellFailure::Following {
                        curve: c.name.clone(),
                        error: e.clone(),
                    }),
                    (Ok(_), None | Some(Ok(_))) => None,
                })
        });
    Ok(match failure {
        Some(why) => Err(why),
        None => Ok(Measures::of(&runs, &scene.cfv)),
    })
}

/// How a cell's yaws were spent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Spent {
    /// Placements planned (every configuration reachable).
    planned: usize,
    /// Placements reachable but not planned ([`CellSearch`]).
    pruned: usize,
}

/// One cell of the grid being searched: its yaws at `(x, y, z)`, each solved for its
/// configurations and bounded ([`cycle_bound`]); the reachable ones planned in the order of
/// their bound, the best yaw's measures kept (ties to the first yaw).
///
/// A yaw is not planned when its bound is over the bound it is given (the best cycle of the
/// grid's first round, [`search`]) or over the cell's best so far: it could not have beaten
/// either. So the grid's best placement is exactly what planning every yaw would give, and so is
/// each cell's best unless a yaw was pruned by the grid's bound alone. A yaw whose leg has no
/// path (searched to its limit, seconds) is skipped whenever its bound lets it be.
struct CellSearch {
    x: f64,
    y: f64,
    /// Each yaw's robot and tasks, or why it is out of reach.
    placed: Vec<(RobotModel, Reached)>,
    /// The reachable yaws' indices and bounds, lowest bound first.
    order: Vec<(usize, f64)>,
    /// How many of `order` have been planned or pruned.
    done: usize,
    best: Option<(usize, Measures)>,
    failed: Vec<Option<CellFailure>>,
    /// The lowest bound of a yaw pruned.
    pruned_bound: Option<f64>,
    spent: Spent,
}

impl CellSearch {
    fn new(
        robot: &RobotModel,
        (x, y, z): (f64, f64, f64),
        yaws: &[f64],
        scene: &Scene,
        file: &SceneFile,
    ) -> Self {
        let placed: Vec<(RobotModel, Reached)> = yaws
            .iter()
            .map(|&yaw| {
                let mut r = robot.clone();
                r.mount = from_xyz_rpy([x, y, z], [0.0, 0.0, yaw.to_radians()]);
                let reached = reach_all(&r, scene, file);
                (r, reached)
            })
            .collect();
        let mut order: Vec<(usize, f64)> = placed
            .iter()
            .enumerate()
            .filter_map(|(i, (r, t))| t.as_ref().ok().map(|t| (i, cycle_bound(r, t))))
            .collect();
        order.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        Self {
            x,
            y,
            failed: (0..placed.len()).map(|_| None).collect(),
            placed,
            order,
            done: 0,
            best: None,
            pruned_bound: None,
            spent: Spent::default(),
        }
    }

    /// The best cycle so far.
    fn best_cycle(&self) -> Option<f64> {
        self.best.as_ref().map(|(_, m)| m.cycle_s)
    }

    /// Plans the next yaws in order until `count` of them are done, pruning by `bound` and the
    /// cell's best.
    fn run(
        &mut self,
        count: usize,
        bound: f64,
        (scene, learned): (&Scene, &[Learning]),
        control: &JobControl,
    ) -> Result<(), RunError> {
        while self.done < count.min(self.order.len()) {
            let (i, lb) = self.order[self.done];
            self.done += 1;
            if lb > bound || self.best_cycle().is_some_and(|b| lb > b) {
                self.spent.pruned += 1;
                self.pruned_bound = Some(self.pruned_bound.map_or(lb, |p: f64| p.min(lb)));
                continue;
            }
            let (r, Ok(tasks)) = &self.placed[i] else {
                continue;
            };
            self.spent.planned += 1;
            match evaluate(r, scene, tasks, learned, control)? {
                Ok(m) => {
                    let better = self.best.as_ref().is_none_or(|(j, b)| {
                        m.cycle_s.total_cmp(&b.cycle_s).then(i.cmp(j)).is_lt()
                    });
                    if better {
                        self.best = Some((i, m));
                    }
                }
                Err(e) => self.failed[i] = Some(e),
            }
        }
        Ok(())
    }

    /// The cell's report: the best yaw's measures, or the first yaw's reason.
    fn finish(self, yaws: &[f64]) -> (PlacementCell, Spent) {
        let (x, y, spent) = (self.x, self.y, self.spent);
        let pruned = self.pruned_bound;
        let cell = match self.best {
            Some((i, m)) => PlacementCell {
                x,
                y,
                yaw_deg: Some(yaws[i]),
                why: None,
                cycle_at_least_s: None,
                yaws_pruned: spent.pruned,
                run: Some(m),
            },
            None => PlacementCell {
                x,
                y,
                yaw_deg: None,
                why: self
                    .placed
                    .iter()
                    .zip(self.failed)
                    .find_map(|((_, reached), f)| match (reached, f) {
                        (Err(u), _) => Some(CellFailure::Unreachable(u.clone()).to_string()),
                        (Ok(_), f) => f.map(|e| e.to_string()),
                    })
                    .or_else(|| {
                        pruned.map(|lb| {
                            format!(
                                "pruned: no yaw's cycle can be under {lb:.3} s, over the best \
                                 placement's"
                            )
                        })
                    }),
                cycle_at_least_s: pruned,
                yaws_pruned: spent.pruned,
                run: None,
            },
        };
        (cell, spent)
    }
}

/// The index of the cell with the shortest cycle, and its best placement.
fn best_of(cells: &[PlacementCell]) -> (Option<usize>, Option<BestCell>) {
    let best_cell = cells
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.best().map(|(_, t)| (i, t)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i);
    let best = best_cell.and_then(|i| {
        let c = &cells[i];
        c.best().map(|(yaw_deg, cycle_s)| BestCell {
            x: c.x,
            y: c.y,
            yaw_deg,
            cycle_s,
        })
    });
    (best_cell, best)
}

/// `best.ron`'s path and text: the scene file with the robot bolted at `best` (height `z`),
/// checked by the scene reader before anything is written.
fn best_scene(
    file: &SceneFile,
    best: &BestCell,
    z: f64,
    out: &Path,
) -> Result<(std::path::PathBuf, String), RunError> {
    let mut f = file.clone();
    f.robot.mount = Some(PoseSpec {
        xyz: [best.x, best.y, z],
        rpy_deg: [0.0, 0.0, best.yaw_deg],
    });
    let text = ron::ser::to_string_pretty(&f, ron::ser::PrettyConfig::default())?;
    let path = out.join("best.ron");
    Scene::from_str(&text, &path)?;
    Ok((path, text))
}

/// Writes `placement.json`, `placement.png` and `best.ron` (when there is a best) into `out`,
/// each through a temporary file.
fn write_placement(
    out: &Path,
    report: &PlacementReport,
    png: &[u8],
    best: Option<&str>,
) -> Result<(), RunError> {
    let write = |f: &str, bytes: &[u8]| {
        let path = out.join(f);
        rpar_core::io::write_atomic(&path, bytes).map_err(|source| RunError::Write { path, source })
    };
    write(
        "placement.json",
        serde_json::to_string_pretty(report)?.as_bytes(),
    )?;
    write("placement.png", png)?;
    if let Some(text) = best {
        write("best.ron", text.as_bytes())?;
    }
    Ok(())
}

/// Searches `grid` for `robot` (loaded on the scene's mount, whose height it keeps; the scene's
/// tasks as tool poses in `file`), cells side by side on the current pool, each cell's yaws in
/// turn; writes `placement.json`, `placement.png` and, when some placement does every task,
/// `best.ron` into `out` once every cell is done. Cancelled, it stops within a plan iteration
/// and writes nothing.
pub fn search(
    robot: &RobotModel,
    name: &str,
    scene: &Scene,
    file: &SceneFile,
    grid: &Grid,
    out: &Path,
    tally: &Tally,
    control: &JobControl,
) -> Result<PlacementReport, RunError> {
    use rayon::prelude::*;
    let z = robot.mount.translation.vector.z;
    let cells = grid.cells();
    let yaws = grid.yaws();
    tally.begin(Unit::Cells, cells.len());
    let learned = learn_curves(&scene.curves, control);
    let context = (scene, learned.as_slice());
    // First round: each cell's yaw of lowest bound, side by side. Its best cycle bounds the
    // second round, in which every other yaw that could beat it is planned.
    let mut searches: Vec<CellSearch> = cells
        .par_iter()
        .map(|&(x, y)| {
            if control.cancelled() {
                return Err(RunError::Cancelled);
            }
            tally.start(&format!("({x:.2}, {y:.2})"));
            let mut c = CellSearch::new(robot, (x, y, z), &yaws, scene, file);
            c.run(1, f64::INFINITY, context, control)?;
            Ok(c)
        })
        .collect::<Result<_, RunError>>()?;
    let bound = searches
        .iter()
        .filter_map(CellSearch::best_cycle)
        .fold(f64::INFINITY, f64::min);
    searches
        .par_iter_mut()
        .try_for_each(|c| -> Result<(), RunError> {
            if control.cancelled() {
                return Err(RunError::Cancelled);
            }
            c.run(usize::MAX, bound, context, control)?;
            let ok = if c.best.is_some() { "ok" } else { "no" };
            tally.finish(&format!("({:.2}, {:.2})", c.x, c.y), ok);
            Ok(())
        })?;
    let evaluated: Vec<(PlacementCell, Spent)> =
        searches.into_iter().map(|c| c.finish(&yaws)).collect();
    let planned = evaluated.iter().map(|(_, s)| s.planned).sum();
    let pruned = evaluated.iter().map(|(_, s)| s.pruned).sum();
    let results: Vec<PlacementCell> = evaluated.into_iter().map(|(c, _)| c).collect();
    if control.cancelled() {
        return Err(RunError::Cancelled);
    }
    let (best_cell, best) = best_of(&results);
    std::fs::create_dir_all(out).map_err(|source| RunError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let best_scene = best.map(|b| best_scene(file, &b, z, out)).transpose()?;
    let heat: Vec<Heat> = results
        .iter()
        .map(|c| match (c.best(), c.cycle_at_least_s) {
            (Some((_, t)), _) => Heat::Cycle(t),
            (None, Some(t)) => Heat::AtLeast(t),
            (None, None) => Heat::Nothing,
        })
        .collect();
    let png = crate::plot::placement_heat_map(
        &format!("{name}: cycle time by base placement (best yaw per cell)"),
        &Grid::axis(grid.x0, grid.x1, grid.step),
        &Grid::axis(grid.y0, grid.y1, grid.step),
        &heat,
        best_cell,
    )?;
    let report = PlacementReport {
        robot: name.to_string(),
        grid: GridReport {
            x0: grid.x0,
            y0: grid.y0,
            x1: grid.x1,
            y1: grid.y1,
            step: grid.step,
            yaw_step_deg: grid.yaw_step,
        },
        z,
        placements_tried: cells.len() * yaws.len(),
        placements_planned: planned,
        placements_pruned: pruned,
        cells: results,
        best_cell,
        best,
        best_scene: best_scene.as_ref().map(|(p, _)| p.clone()),
    };
    write_placement(
        out,
        &report,
        &png,
        best_scene.as_ref().map(|(_, t)| t.as_str()),
    )?;
    Ok(report)
}
