//! The planner's controls in the plan step, drawn from plain state so that a test can click
//! them: the search and its settings, Plan (disabled, with the reason, until a CFV and a goal
//! exist), Cancel while a job runs, its progress and a failed leg.

use bevy_egui::egui;
use rpar_core::plan::PlannerChoice;
use rpar_schedule::JobProgress;

use crate::tools::{beam_settings, planner_limits};
use crate::{AMBER, RED};

/// What the planner's controls show, as plain state (a test draws and clicks them).
#[derive(Debug, Clone)]
pub struct PlannerView<'a> {
    /// The settings now.
    pub settings: &'a rpar_core::plan::TaskSettings,
    /// A plan job is running.
    pub running: bool,
    /// Whether Plan can start, or why not (no CFV, no goal).
    pub ready: Result<(), String>,
    /// The running job's progress.
    pub progress: Option<&'a JobProgress>,
    /// The failed leg (0-based) and why.
    pub failed: Option<(usize, String)>,
    /// The selection's refusal, if any.
    pub selection_error: Option<&'a str>,
}

/// What the planner's controls ask for.
#[derive(Debug, Clone, PartialEq)]
pub enum PlannerAction {
    /// New settings.
    Settings(rpar_core::plan::TaskSettings),
    /// Plan the selection.
    Plan,
    /// Stop the running job.
    Cancel,
}

/// The planner's settings, Plan (disabled with the reason until there is a CFV and a goal) and
/// Cancel, the progress and the failure; returns what was asked for.
pub fn planner_controls(ui: &mut egui::Ui, v: &PlannerView) -> Vec<PlannerAction> {
    let mut out = Vec::new();
    let mut settings = v.settings.clone();
    let s = &mut settings;
    ui.add_enabled_ui(!v.running, |ui| {
        let beam = matches!(s.planner, PlannerChoice::Beam { .. });
        egui::ComboBox::from_label("planner")
            .selected_text(if beam {
                "beam search (§3.3)"
            } else {
                "RRT-Connect"
            })
            .show_ui(ui, |ui| {
                if ui.selectable_label(beam, "beam search (§3.3)").clicked() && !beam {
                    s.planner = PlannerChoice::default();
                }
                if ui.selectable_label(!beam, "RRT-Connect").clicked() {
                    s.planner = PlannerChoice::RrtConnect;
                }
            });
        beam_settings(ui, &mut s.planner);
        planner_limits(ui, s);
    });
    if settings != *v.settings {
        out.push(PlannerAction::Settings(settings));
    }
    ui.horizontal(|ui| {
        let plan = ui.add_enabled(!v.running && v.ready.is_ok(), egui::Button::new("Plan"));
        if plan.clicked() {
            out.push(PlannerAction::Plan);
        }
        if v.running && ui.button("Cancel").clicked() {
            out.push(PlannerAction::Cancel);
        }
    });
    if let Err(why) = &v.ready {
        ui.colored_label(AMBER, why);
    }
    if let Some(e) = v.selection_error {
        ui.colored_label(RED, e);
    }
    if v.running
        && let Some(p) = v.progress
    {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(format!(
                "{} · iteration {} · best dist-to-goal {:.2}° · {:.1} s",
                p.phase,
                p.iteration,
                p.best.to_degrees(),
                p.elapsed
            ));
        });
    }
    if let Some((leg, error)) = &v.failed {
        ui.colored_label(RED, format!("leg {}: {error}", leg + 1));
    }
    out
}
