//! "Compare robots" in the plan step, drawn from plain state (so that a test can draw it and
//! click it): tick candidate robots, run them on the session's tasks side by side, read the
//! table, and load any candidate's path to watch it play back.

use bevy_egui::egui;
use rpar_compare::{CompareCommand, CompareTable};

use crate::{GREEN, RED};

/// What the compare tool shows.
#[derive(Debug, Clone, Copy)]
pub struct CompareView<'a> {
    /// The robots offered as candidates.
    pub robots: &'a [String],
    /// The robots ticked.
    pub ticked: &'a [String],
    /// While a comparison runs: candidates done, candidates, seconds.
    pub progress: Option<(usize, usize, f64)>,
    /// The last table, or why there is none.
    pub table: Option<&'a Result<CompareTable, String>>,
    /// The candidate whose path is loaded, if any.
    pub viewing: Option<&'a str>,
    /// What the last command did.
    pub message: Option<&'a Result<String, String>>,
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{x:.digits$}"))
}

/// Draws the tool; returns the commands its widgets ask for.
pub fn compare_panel(ui: &mut egui::Ui, view: &CompareView) -> Vec<CompareCommand> {
    let mut out = Vec::new();
    // Wrap at the visible width, whatever a wider table above made of the panel's.
    let visible = ui.clip_rect().right() - ui.cursor().left() - 6.0;
    if visible > 100.0 {
        ui.set_max_width(visible);
    }
    ui.label(
        "Each robot ticked runs this session's tasks on its painted CFV (the tool poses solved \
         again for it), side by side, through rpar compare.",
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
        Some((done, total, secs)) => {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label(format!("{done} of {total} robots done · {secs:.1} s"));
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
    match view.table {
        Some(Ok(t)) => table(ui, t, view.viewing, &mut out),
        Some(Err(e)) => {
            ui.colored_label(RED, e);
        }
        None => {}
    }
    if view.viewing.is_some() && ui.button("Back to the session's robot").clicked() {
        out.push(CompareCommand::View(None));
    }
    match view.message {
        Some(Ok(t)) => {
            ui.colored_label(GREEN, t);
        }
        Some(Err(t)) => {
            ui.colored_label(RED, t);
        }
        None => {}
    }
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
            for r in &t.rows {
                let best = t.best.as_deref() == Some(r.robot.as_str());
                let name = if best {
                    format!("{} ★", r.robot)
                } else {
                    r.robot.clone()
                };
                let color = if r.status == "ok" { GREEN } else { RED };
                let label = ui.colored_label(color, name);
                let hover = match (&r.why, r.planning_ms) {
                    (Some(why), _) => format!("{}: {why}", r.status),
                    (None, Some(ms)) => format!("{}; planned in {ms:.0} ms", r.status),
                    (None, None) => r.status.clone(),
                };
                label.on_hover_text(hover);
                ui.label(if r.status == "ok" {
                    format!("{}/{}", r.legs.0, r.legs.1)
                } else {
                    r.status.clone()
                });
                ui.label(cell(r.cycle_s, 2));
                ui.label(cell(r.effort, 1));
                ui.label(
                    r.peak_torque_ratio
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
        for r in t.rows.iter().filter(|r| r.status == "ok") {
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
