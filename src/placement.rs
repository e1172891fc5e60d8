//! `rpar compare --place`: where to bolt the robot. A grid of base placements (x, y and yaw on
//! the bench, in B) is searched: each placement is first checked cheaply (every task
//! configuration's tool pose has an IK solution inside the CFV), and only those that pass are
//! planned, with the planner `rpar run` uses (`rpar_core::plan::plan_task`). The score is the
//! cycle time of all the tasks; the best placement is written as a scene.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rpar_core::job::JobControl;
use rpar_core::plan::plan_task;
use rpar_core::pose::from_xyz_rpy;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{Joints, RobotModel};
use rpar_scene::{PoseSpec, Scene, SceneFile};
use serde_json::{Value, json};

use crate::CliError;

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

impl Grid {
    /// `x0,y0,x1,y1[,step[,yaw_step_deg]]` (defaults 0.1 m and 90°).
    pub fn parse(text: &str) -> Result<Self, CliError> {
        let v: Result<Vec<f64>, _> = text.split(',').map(|s| s.trim().parse::<f64>()).collect();
        let v = v.map_err(|e| CliError::bad_input(format!("--place \"{text}\": {e}")))?;
        if !(4..=6).contains(&v.len()) || v.iter().any(|x| !x.is_finite()) {
            return Err(CliError::bad_input(format!(
                "--place \"{text}\": expected x0,y0,x1,y1[,step[,yaw_step_deg]] as finite numbers"
            )));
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
            return Err(CliError::bad_input(format!(
                "--place \"{text}\": the step must be positive and the yaw step in (0, 360]°"
            )));
        }
        if g.cells().len() * g.yaws().len() > 20_000 {
            return Err(CliError::bad_input(format!(
                "--place \"{text}\": more than 20,000 placements; use a larger step"
            )));
        }
        Ok(g)
    }

    fn axis(a: f64, b: f64, step: f64) -> Vec<f64> {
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

/// One placement's outcome: cycle time, or why it fails.
fn evaluate(robot: &RobotModel, scene: &Scene, file: &SceneFile) -> Result<f64, String> {
    let v = Validator::new(robot, &scene.cfv, &[], CheckSettings::default());
    let mut configs: Vec<Vec<Joints>> = Vec::new();
    for (t, solved) in file
        .tasks
        .iter()
        .zip(crate::compare_cmd::solve_configurations(robot, scene, file))
    {
        let qs: Result<Vec<Joints>, String> = solved
            .into_iter()
            .enumerate()
            .map(|(i, q)| q.map_err(|why| format!("{} #{i}: {why}", t.name)))
            .collect();
        configs.push(qs?);
    }
    let mut cycle = 0.0;
    for (t, qs) in file.tasks.iter().zip(&configs) {
        let plan = plan_task(robot, &v, qs, &t.settings, &JobControl::none())
            .map_err(|(leg, e)| format!("{} leg {}: {e}", t.name, leg + 1))?;
        cycle += plan.timed.duration;
    }
    Ok(cycle)
}

/// Searches the grid for `robot` (already loaded, the scene's tasks as tool poses in `file`);
/// writes `placement.json`, `placement.png` and, when one placement does every task,
/// `best.ron`. Returns the report.
pub fn search(
    robot: &RobotModel,
    name: &str,
    scene: &Scene,
    file: &SceneFile,
    grid: &Grid,
    jobs: usize,
    out: &Path,
) -> Result<Value, CliError> {
    let z = robot.mount.translation.vector.z;
    let cells = grid.cells();
    let yaws = grid.yaws();
    let all: Vec<(usize, f64)> = (0..cells.len())
        .flat_map(|c| yaws.iter().map(move |&y| (c, y)))
        .collect();
    let results: Mutex<Vec<Option<Result<f64, String>>>> = Mutex::new(vec![None; all.len()]);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(c, yaw)) = all.get(i) else { break };
                    let (x, y) = cells[c];
                    let mut r = robot.clone();
                    r.mount = from_xyz_rpy([x, y, z], [0.0, 0.0, yaw.to_radians()]);
                    let outcome = evaluate(&r, scene, file);
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(outcome);
                    }
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    if n % 10 == 0 || n == all.len() {
                        eprintln!("rpar compare --place: {n} of {} placements", all.len());
                    }
                }
            });
        }
    });
    let results: Vec<Result<f64, String>> = results
        .into_inner()
        .map_err(|_| CliError::Internal("a placement's thread panicked".into()))?
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("not evaluated".into())))
        .collect();
    // Per cell, its best yaw.
    let mut per_cell: Vec<(Option<(f64, f64)>, String)> = vec![(None, String::new()); cells.len()];
    for ((c, yaw), r) in all.iter().zip(&results) {
        match r {
            Ok(t) if per_cell[*c].0.is_none_or(|(b, _)| *t < b) => {
                per_cell[*c].0 = Some((*t, *yaw))
            }
            Err(e) if per_cell[*c].1.is_empty() => per_cell[*c].1 = e.clone(),
            _ => {}
        }
    }
    let best = per_cell
        .iter()
        .enumerate()
        .filter_map(|(c, (b, _))| b.map(|(t, yaw)| (c, t, yaw)))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let placements: Vec<Value> = cells
        .iter()
        .zip(&per_cell)
        .map(|((x, y), (b, why))| match b {
            Some((t, yaw)) => json!({"x": x, "y": y, "yaw_deg": yaw, "cycle_s": t}),
            None => json!({"x": x, "y": y, "cycle_s": Value::Null, "why": why}),
        })
        .collect();
    let best_json = best
        .map(|(c, t, yaw)| json!({"x": cells[c].0, "y": cells[c].1, "yaw_deg": yaw, "cycle_s": t}));
    let report = json!({
        "robot": name,
        "grid": {"x0": grid.x0, "y0": grid.y0, "x1": grid.x1, "y1": grid.y1, "step": grid.step, "yaw_step_deg": grid.yaw_step},
        "placements_tried": all.len(),
        "placements_planned": results
            .iter()
            .filter(|r| match r {
                Ok(_) => true,
                Err(e) => e.contains(" leg "),
            })
            .count(),
        "cells": placements,
        "best": best_json,
    });
    let text = serde_json::to_string_pretty(&report)?;
    let write = |f: &str, bytes: &[u8]| {
        rpar_core::io::write_atomic(&out.join(f), bytes)
            .map_err(|e| CliError::write(out.join(f), e))
    };
    write("placement.json", text.as_bytes())?;
    let heat: Vec<Option<f64>> = per_cell.iter().map(|(b, _)| b.map(|(t, _)| t)).collect();
    let xs = Grid::axis(grid.x0, grid.x1, grid.step);
    let png = rpar::plot::placement_heat_map(
        &format!("{name}: cycle time by base placement (best yaw per cell)"),
        &xs,
        &Grid::axis(grid.y0, grid.y1, grid.step),
        &heat,
        best.map(|(c, _, _)| c),
    )?;
    write("placement.png", &png)?;
    if let Some((c, _, yaw)) = best {
        let mut f = file.clone();
        f.robot.mount = Some(PoseSpec {
            xyz: [cells[c].0, cells[c].1, z],
            rpy_deg: [0.0, 0.0, yaw],
        });
        let text = ron::ser::to_string_pretty(&f, ron::ser::PrettyConfig::default())
            .map_err(|e| CliError::Internal(format!("cannot format the scene: {e}")))?;
        Scene::from_str(&text, &out.join("best.ron"))?;
        write("best.ron", text.as_bytes())?;
    }
    Ok(report)
}
