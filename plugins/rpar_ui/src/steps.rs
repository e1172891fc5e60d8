//! The left panel's workflow: the methodology, its steps (done ✔, here ▶, or why not yet on
//! hover) and Back / Next, drawn from plain state so that a test can click it. Next is
//! disabled, with the reason beside it, until the next step's input exists; a step of the list
//! is clickable when it is earlier or its input exists.

use bevy_egui::egui;
use rpar_schedule::{Methodology, Navigate, Step, WorkflowFacts};

use crate::{AMBER, PANEL_WIDTH};

/// What the workflow list shows.
#[derive(Debug, Clone, Copy)]
pub struct StepsView<'a> {
    /// The methodology followed.
    pub methodology: Methodology,
    /// The step the session is at.
    pub current: Step,
    /// What the session has so far.
    pub facts: &'a WorkflowFacts,
    /// Why the workflow refused the last move.
    pub message: Option<&'a str>,
}

/// Draws the list; returns the navigation its clicks ask for.
pub fn steps_panel(ui: &mut egui::Ui, v: &StepsView) -> Vec<Navigate> {
    let mut out = Vec::new();
    let m = v.methodology;
    egui::ComboBox::from_id_salt("methodology")
        .selected_text(m.title())
        .width(PANEL_WIDTH - 20.0)
        .show_ui(ui, |ui| {
            for o in [Methodology::ClassI, Methodology::ClassII] {
                if ui.selectable_label(o == m, o.title()).clicked() && o != m {
                    out.push(Navigate::Follow(o));
                }
            }
        });
    let steps = m.steps();
    let here_at = steps.iter().position(|s| *s == v.current);
    for (i, s) in steps.iter().enumerate() {
        let here = *s == v.current;
        let mark = if here {
            "▶"
        } else if v.facts.done(*s) {
            "✔"
        } else {
            "•"
        };
        let text = egui::RichText::new(format!("{mark} {}. {}", i + 1, s.title()));
        let text = if here { text.strong() } else { text };
        let earlier = here_at.is_some_and(|h| i < h);
        let missing = v.facts.missing(*s);
        let r = ui.add_enabled(
            here || earlier || missing.is_none(),
            egui::Button::selectable(here, text),
        );
        let r = match &missing {
            Some(why) if !earlier => r.on_disabled_hover_text(why),
            _ => r,
        };
        if r.clicked() && !here {
            out.push(Navigate::Goto(*s));
        }
    }
    let next = here_at.and_then(|h| steps.get(h + 1));
    let blocked = next.and_then(|s| v.facts.missing(*s));
    ui.horizontal(|ui| {
        if ui.button("◀ Back").clicked() {
            out.push(Navigate::Back);
        }
        let n = ui.add_enabled(
            next.is_some() && blocked.is_none(),
            egui::Button::new("Next ▶"),
        );
        if n.clicked() {
            out.push(Navigate::Next);
        }
    });
    if let Some(why) = &blocked {
        ui.small(format!("next: {why}"));
    }
    if let Some(why) = v.message {
        ui.colored_label(AMBER, why);
    }
    out
}
