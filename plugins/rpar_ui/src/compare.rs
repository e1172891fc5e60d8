//! "Compare robots" in the plan step, drawn from plain state (so that a test can draw it and
//! click it): tick candidate robots, run them on the session's tasks side by side, read the
//! table, and load any candidate's path to watch it play back.

use bevy_egui::egui;
use rpar_compare::{CompareCommand, CompareTable, JobStatus, PlaceSearch, PlacementMap, RowStatus};

use rpar_schedule::Notice;

use crate::{GREEN, RED};

/// What the compare tool shows.
#[derive(Debug, Clone, Copy)]
pub struct CompareView<'a> {
    /// The robots offered as candidates.
    pub robots: &'a [String],
    /// The robots ticked.
    pub ticked: &'a [String],
    /// While a comparison or placement search runs: how far it is.
    pub progress: Option<&'a JobStatus>,
    /// The last table, or why there is none.
    pub table: Option<&'a CompareTable>,
    /// The candidate whose path is loaded, if any.
    pub viewing: Option<&'a str>,
    /// What the last command did.
    pub message: Option<&'a Notice>,
    /// The last placement search's map.
    pub placement: Option<&'a PlacementMap>,
}

/// The placement search's rectangle and spacings as the user sets them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaceForm {
    /// `[x0, y0, x1, y1]` in B (m).
    pub area: [f64; 4],
    /// Spacing of the cells (m).
    pub step: f64,
    /// Spacing of the yaws (degrees).
    pub yaw_step_deg: f64,
}

impl Default for PlaceForm {
    fn default() -> Self {
        Self {
            area: [-0.4, -0.4, 0.4, 0.4],
            step: 0.1,
            yaw_step_deg: 90.0,
        }
    }
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{x:.digits$}"))
}

/// Draws the tool; returns the commands its widgets ask for.
pub fn compare_panel(
    ui: &mut egui::Ui,
    view: &CompareView,
    form: &mut PlaceForm,
) -> Vec<CompareCommand> {
    let mut out = Vec::new();
    // Wrap at the visible width, whatever a wider table above made of the panel's.
    let visible = ui.clip_rect().right() - ui.cursor().left() - 6.0;
    if visible > 100.0 {
        ui.set_max_width(visible);
    }
    ui.label(
        "Each robot ticked runs this session's tasks on its painted CFV (the tool poses solved \
         again for it), side by side, as rpar compare runs them.",
    );
    ui.horizontal_wrapped(|ui| {
        for r in view.robots {
            let mut on = view.ticked.contains(r);
            if ui.checkbox(&mut on, r.as_str()).changed() {
                out.push(CompareCommand::Toggle(r.clone()));
            }
        }
    });
    match view.progress {
        Some(s) => {
            let p = &s.progress;
            ui.horizontal_wrapped(|ui| {
                ui.spinner();
                ui.label(format!(
                    "{} of {} {} done · {:.1} s",
                    p.done,
                    p.total,
                    p.unit.plural(),
                    s.elapsed
                ));
                if !p.running.is_empty() {
                    ui.weak(format!("running {}", p.running.join(", ")));
                }
                if ui.button("Cancel").clicked() {
                    out.push(CompareCommand::Cancel);
                }
            });
        }
        None => {
            if ui
                .add_enabled(!view.ticked.is_empty(), egui::Button::new("Compare"))
                .on_disabled_hover_text("tick at least one robot")
                .clicked()
            {
                out.push(CompareCommand::Start);
            }
        }
    }
    if let Some(t) = view.table {
        table(ui, t, view.viewing, &mut out);
    }
    if view.viewing.is_some() && ui.button("Back to the session's robot").clicked() {
        out.push(CompareCommand::View(None));
    }
    place_section(ui, view, form, &mut out);
    crate::outcome_line(ui, view.message);
    out
}

/// The rows and the best named; below them a play button for each robot that did every task.
fn table(
    ui: &mut egui::Ui,
    t: &CompareTable,
    viewing: Option<&str>,
    out: &mut Vec<CompareCommand>,
) {
    egui::Grid::new("compare_rows")
        .striped(true)
        .show(ui, |ui| {
            for h in ["robot", "legs", "cycle s", "effort J", "torque"] {
                ui.strong(h);
            }
            ui.end_row();
            for r in &t.robots {
                let best = t.best.as_deref() == Some(r.robot.as_str());
                let m = r.run.as_ref();
                let ok = r.status == RowStatus::Ok;
                let name = if best {
                    format!("{} ★", r.robot)
                } else {
                    r.robot.clone()
                };
                let color = if ok { GREEN } else { RED };
                let label = ui.colored_label(color, name);
                let status = r.status.as_str();
                let hover = match (r.why(), m) {
                    (Some(why), _) => format!("{status}: {why}"),
                    (None, Some(m)) => format!("{status}; planned in {:.0} ms", m.planning_ms),
                    (None, None) => status.to_string(),
                };
                label.on_hover_text(hover);
                ui.label(match m.filter(|_| ok) {
                    Some(m) => format!("{}/{}", m.legs_found, m.legs),
                    None => status.to_string(),
                });
                ui.label(cell(m.map(|m| m.cycle_s), 2));
                ui.label(cell(m.map(|m| m.effort), 1));
                ui.label(
                    m.and_then(|m| m.peak_torque_ratio)
                        .map_or_else(|| "—".into(), |x| format!("{:.0} %", x * 100.0)),
                );
                ui.end_row();
            }
        });
    ui.label(match &t.best {
        Some(b) => format!("best (every task, shortest cycle, then least effort): {b}"),
        None => "no robot does every task".into(),
    });
    ui.horizontal_wrapped(|ui| {
        for r in t.robots.iter().filter(|r| r.status == RowStatus::Ok) {
            let playing = viewing == Some(r.robot.as_str());
            if ui
                .add_enabled(!playing, egui::Button::new(format!("play {}", r.robot)))
                .on_hover_text("load its robot and path, and play it over the camera image")
                .clicked()
            {
                out.push(CompareCommand::View(Some(r.robot.clone())));
            }
        }
    });
}

/// "Where to bolt it": the rectangle of the bench searched for the one robot ticked, the map's
/// summary, and the move to its best cell.
fn place_section(
    ui: &mut egui::Ui,
    view: &CompareView,
    form: &mut PlaceForm,
    out: &mut Vec<CompareCommand>,
) {
    ui.separator();
    ui.strong("Where to bolt it");
    egui::Grid::new("place_form").show(ui, |ui| {
        let metres = |ui: &mut egui::Ui, label: &str, v: &mut f64| {
            ui.label(label);
            ui.add(
                egui::DragValue::new(v)
                    .speed(0.01)
                    .range(-5.0..=5.0)
                    .suffix(" m"),
            );
        };
        metres(ui, "x from", &mut form.area[0]);
        metres(ui, "to", &mut form.area[2]);
        ui.end_row();
        metres(ui, "y from", &mut form.area[1]);
        metres(ui, "to", &mut form.area[3]);
        ui.end_row();
        ui.label("cells every");
        ui.add(
            egui::DragValue::new(&mut form.step)
                .speed(0.01)
                .range(0.02..=1.0)
                .suffix(" m"),
        );
        ui.label("yaw every");
        ui.add(
            egui::DragValue::new(&mut form.yaw_step_deg)
                .speed(1.0)
                .range(5.0..=360.0)
                .suffix("°"),
        );
        ui.end_row();
    });
    let one = match view.ticked {
        [r] => Some(r.clone()),
        _ => None,
    };
    let label = one.as_ref().map_or_else(
        || "Search placements".to_string(),
        |r| format!("Search placements of {r}"),
    );
    if ui
        .add_enabled(
            one.is_some() && view.progress.is_none(),
            egui::Button::new(label),
        )
        .on_disabled_hover_text("tick exactly one robot")
        .clicked()
        && let Some(robot) = one
    {
        out.push(CompareCommand::Place(PlaceSearch {
            robot,
            area: form.area,
            step: form.step,
            yaw_step_deg: form.yaw_step_deg,
        }));
    }
    if let Some(m) = view.placement {
        let ok = m.cells.iter().filter(|c| c.best().is_some()).count();
        let pruned = m
            .cells
            .iter()
            .filter(|c| c.best().is_none() && c.cycle_at_least_s.is_some())
            .count();
        let pruned = if pruned > 0 {
            format!(" ({pruned} more not planned: they cannot beat the best, grey)")
        } else {
            String::new()
        };
        match m.best {
            Some(b) => {
                ui.label(format!(
                    "{}: {ok} of {} cells do every task{pruned}; best at ({:.2}, {:.2}) m, yaw \
                     {:.0}°, {:.2} s (outlined in the view)",
                    m.robot,
                    m.cells.len(),
                    b.x,
                    b.y,
                    b.yaw_deg,
                    b.cycle_s
                ));
                if ui
                    .add_enabled(
                        m.best_scene.is_some(),
                        egui::Button::new("Move the robot there"),
                    )
                    .clicked()
                {
                    out.push(CompareCommand::UseBestPlacement);
                }
            }
            None => {
                ui.colored_label(
                    RED,
                    format!(
                        "{}: no cell of the {} lets it do every task",
                        m.robot,
                        m.cells.len()
                    ),
                );
            }
        }
    }
}
