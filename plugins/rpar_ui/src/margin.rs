//! "Measure tracking error" in the paint step, drawn from plain state so that a test can click
//! it: hold the probe still, read the spread of its tip, the base's jitter and what the corner
//! fits imply, and take their sum as eq. (3)'s tracking error, or keep the typed one.

use bevy_egui::egui;
use rpar_core::tracking::{MarginError, TrackingMargin};

use crate::RED;

/// What the measurement tool shows.
#[derive(Debug, Clone, Copy)]
pub struct MarginView<'a> {
    /// The fraction of the still stretch done, while measuring.
    pub progress: Option<f64>,
    /// Frames collected so far.
    pub frames: usize,
    /// The last result.
    pub result: Option<&'a Result<TrackingMargin, MarginError>>,
    /// The brush's tracking error now (m).
    pub current: f64,
    /// The probe and the base are both tracked now.
    pub probe_live: bool,
}

/// What its buttons ask for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MarginAction {
    /// Start measuring.
    Start,
    /// Stop measuring.
    Cancel,
    /// Take `b` (m) as the tracking error.
    Use(f64),
}

/// Draws the tool; returns what its buttons ask for.
pub fn margin_panel(ui: &mut egui::Ui, view: &MarginView) -> Vec<MarginAction> {
    let mut out = Vec::new();
    ui.separator();
    ui.strong("Tracking error (eq. 3)");
    if let Some(p) = view.progress {
        ui.label(format!(
            "hold the probe still… {:.0} % ({} frames)",
            p * 100.0,
            view.frames
        ));
        if ui.button("Cancel").clicked() {
            out.push(MarginAction::Cancel);
        }
        return out;
    }
    let start = ui.add_enabled(view.probe_live, egui::Button::new("Measure tracking error"));
    if !view.probe_live {
        ui.small("the probe and the base must be seen to measure");
    }
    if start.clicked() {
        out.push(MarginAction::Start);
    }
    match view.result {
        Some(Ok(m)) => {
            ui.monospace(format!(
                "tip spread {:.2} mm · base jitter {:.2} mm · corner fits {:.2} mm · pivot {:.2} mm",
                m.tip_3sigma * 1e3,
                m.base_jitter_3sigma * 1e3,
                m.fit_p99 * 1e3,
                m.pivot_residual * 1e3
            ));
            ui.label(format!(
                "b = {:.1} mm (3σ, {} frames in {:.1} s); the brush uses {:.1} mm",
                m.b * 1e3,
                m.frames,
                m.seconds,
                view.current * 1e3
            ));
            let same = (m.b - view.current).abs() < 5e-5;
            if ui
                .add_enabled(
                    !same,
                    egui::Button::new(format!("Use b = {:.1} mm", m.b * 1e3)),
                )
                .clicked()
            {
                out.push(MarginAction::Use(m.b));
            }
        }
        Some(Err(e)) => {
            ui.colored_label(RED, e.to_string());
        }
        None => {}
    }
    out
}

/// The robot margin `a` that the robot's registration leaves (`(RMS, 1σ)` of the mount, mm:
/// its RMS plus three sigmas), offered in place of the typed one; returns `a` (m) when the user
/// takes it.
pub fn robot_margin_offer(
    ui: &mut egui::Ui,
    registration: Option<(f64, f64)>,
    current_a: f64,
) -> Option<f64> {
    let (rms_mm, sigma_mm) = registration?;
    let a = rpar_core::register::margin_a(rms_mm, sigma_mm);
    ui.label(format!(
        "registration: {rms_mm:.2} mm RMS, mount ±{sigma_mm:.2} mm (1σ)"
    ));
    let same = (a - current_a).abs() < 5e-5;
    ui.add_enabled(
        !same,
        egui::Button::new(format!("Use a = {:.1} mm", a * 1e3)),
    )
    .on_hover_text("eq. (3)'s robot error from the registration: RMS + 3σ")
    .clicked()
    .then_some(a)
}
