//! The Class II tools: recording demonstrations with accept or reject, the polyline, the
//! training job with its live α, β, γ and SSE, the start orientation from the probe, and the
//! follow result with the failure place and the roll that fixes it.

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_egui::egui;
use egui_plot::{Line, Plot};
use rpar_curves::session::{MIN_TRACE_POINTS, first_failure};
use rpar_curves::{
    CurrentCurve, CurveCommand, CurveFailed, CurveGeometry, CurveSettings, DemoCommand, DemoTrace,
    Demonstrations, FollowJob, FollowedPath, JobProgress, LearnHistory, LearnJob, LearnedPath,
    PolylineCommand, SetCurveSettings,
};
use rpar_markers::{LatchProbeAction, ProbeAction, ProbeState, Record};

use crate::tools::message;
use crate::{GREEN, RED};

/// What the curve tools read and write.
#[derive(SystemParam)]
pub(crate) struct CurveTools<'w, 's> {
    pub demos: Res<'w, Demonstrations>,
    pub traces: Query<'w, 's, &'static DemoTrace>,
    pub record: Res<'w, ProbeAction<Record>>,
    pub latch: MessageWriter<'w, LatchProbeAction<Record>>,
    pub demo: MessageWriter<'w, DemoCommand>,
    pub polyline: MessageWriter<'w, PolylineCommand>,
    pub command: MessageWriter<'w, CurveCommand>,
    pub settings: Res<'w, CurveSettings>,
    pub set_settings: MessageWriter<'w, SetCurveSettings>,
    pub current: Res<'w, CurrentCurve>,
    pub probe: Res<'w, ProbeState>,
    pub curves: Query<
        'w,
        's,
        (
            Option<&'static JobProgress>,
            Has<LearnJob>,
            Has<FollowJob>,
            Option<&'static LearnedPath>,
            Option<&'static LearnHistory>,
            Option<&'static CurveGeometry>,
            Option<&'static FollowedPath>,
            Option<&'static CurveFailed>,
        ),
    >,
}

type CurveState<'a> = (
    Option<&'a JobProgress>,
    bool,
    bool,
    Option<&'a LearnedPath>,
    Option<&'a LearnHistory>,
    Option<&'a CurveGeometry>,
    Option<&'a FollowedPath>,
    Option<&'a CurveFailed>,
);

fn state<'a>(c: &'a CurveTools) -> CurveState<'a> {
    c.current
        .entity
        .and_then(|e| c.curves.get(e).ok())
        .unwrap_or((None, false, false, None, None, None, None, None))
}

/// Recording and accepting demonstrations; the polyline.
pub(crate) fn demonstrate_panel(ui: &mut egui::Ui, c: &mut CurveTools) {
    ui.label(
        "Trace the curve with the probe tip several times, each as a separate demonstration: \
         hold Space (or tick record) while tracing, then accept or reject the trace (§4.2).",
    );
    let mut latched = c.record.latched;
    if ui.checkbox(&mut latched, "record").changed() {
        c.latch.write(LatchProbeAction::new(latched));
    }
    let open = c.traces.iter().next();
    match open {
        Some(t) if t.recording => {
            ui.colored_label(GREEN, format!("recording: {} points", t.points.len()));
        }
        Some(t) => {
            let ok = t.points.len() >= MIN_TRACE_POINTS;
            ui.label(format!(
                "finished trace: {} points, {:.0} mm",
                t.points.len(),
                length(&t.points) * 1e3
            ));
            ui.horizontal(|ui| {
                if ui
                    .add_enabled(ok, egui::Button::new("Accept"))
                    .on_disabled_hover_text(format!("needs {MIN_TRACE_POINTS} points"))
                    .clicked()
                {
                    c.demo.write(DemoCommand::Accept);
                }
                if ui.button("Reject").clicked() {
                    c.demo.write(DemoCommand::Reject);
                }
            });
        }
        None if c.record.active => {
            ui.colored_label(RED, "the probe is not seen: nothing is recorded");
        }
        None => {}
    }
    message(ui, &c.demos.message);
    ui.separator();
    ui.strong(format!("{} demonstrations", c.demos.demos.len()));
    let mut remove = None;
    egui::Grid::new("demos").striped(true).show(ui, |ui| {
        for (i, d) in c.demos.demos.iter().enumerate() {
            ui.label(format!("#{}", i + 1));
            ui.label(format!(
                "{} points, {:.0} mm",
                d.points.len(),
                length(&d.points) * 1e3
            ));
            if ui.small_button("×").clicked() {
                remove = Some(i);
            }
            ui.end_row();
        }
    });
    if let Some(i) = remove {
        c.demo.write(DemoCommand::Remove(i));
    }
    if !c.demos.demos.is_empty() && ui.button("Clear all").clicked() {
        c.demo.write(DemoCommand::Clear);
    }
    ui.separator();
    ui.strong("Polyline (optional)");
    ui.label(
        "Right-click near a trace, from the start of the curve to its end, to give the learner \
         its direction and parameterisation.",
    );
    ui.horizontal(|ui| {
        ui.label(format!("{} points", c.demos.polyline.len()));
        if ui.small_button("undo").clicked() {
            c.polyline.write(PolylineCommand::Undo);
        }
        if ui.small_button("clear").clicked() {
            c.polyline.write(PolylineCommand::Clear);
        }
    });
}

fn length(p: &[nalgebra::Vector3<f64>]) -> f64 {
    p.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Settings, the training job and its live history, the result.
pub(crate) fn learn_panel(ui: &mut egui::Ui, c: &mut CurveTools, hidden_text: &mut String) {
    let (progress, learning, _, learned, history, _, _, failed) = state(c);
    let history = history.map(|h| h.0.clone()).unwrap_or_default();
    let progress = progress.cloned();
    let learned = learned.cloned();
    let failed = failed.cloned();
    ui.label(format!(
        "{} demonstrations, {} polyline points",
        c.demos.demos.len(),
        c.demos.polyline.len()
    ));
    learner_settings(ui, c, hidden_text, learning);
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!learning, egui::Button::new("Learn the curve"))
            .clicked()
        {
            c.command.write(CurveCommand::Learn);
        }
        if learning && ui.button("Cancel").clicked() {
            c.command.write(CurveCommand::Cancel);
        }
    });
    message(ui, &c.demos.message.clone().filter(|m| !m.is_done()));
    if learning && let Some(p) = &progress {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(format!("{} {} · {:.1} s", p.phase, p.iteration, p.elapsed));
        });
    }
    if !history.is_empty() {
        history_table(ui, &history);
    }
    if let Some(CurveFailed::Learn(e)) = &failed {
        ui.colored_label(RED, e.to_string());
    }
    if let Some(l) = &learned {
        learned_summary(ui, l);
    }
}

/// The learner's settings: the hidden sizes tried, the evidence cycles and the
/// re-parameterisations; locked while it learns.
fn learner_settings(
    ui: &mut egui::Ui,
    c: &mut CurveTools,
    hidden_text: &mut String,
    learning: bool,
) {
    let mut edited = c.settings.clone();
    ui.add_enabled_ui(!learning, |ui| {
        let s = &mut edited.learn;
        ui.horizontal(|ui| {
            ui.label("hidden units tried");
            let r = ui.add(egui::TextEdit::singleline(hidden_text).desired_width(120.0));
            if !r.has_focus() {
                *hidden_text = s
                    .hidden
                    .iter()
                    .map(|h| h.to_string())
                    .collect::<Vec<_>>()
                    .join(", ");
            }
            if r.changed() {
                let v: Vec<usize> = hidden_text
                    .split([',', ' '])
                    .filter_map(|x| x.trim().parse().ok())
                    .filter(|h| (1..=64).contains(h))
                    .collect();
                if !v.is_empty() {
                    s.hidden = v;
                }
            }
        });
        egui::Grid::new("learner").show(ui, |ui| {
            ui.label("evidence cycles");
            ui.add(egui::DragValue::new(&mut s.cycles).range(1..=100));
            ui.end_row();
            ui.label("re-parameterisations");
            ui.add(egui::DragValue::new(&mut s.reparam_max).range(0..=100));
            ui.end_row();
        });
    });
    if edited != *c.settings {
        c.set_settings.write(SetCurveSettings(edited));
    }
}

/// The last evidence and re-parameterisation rows, and the SSE over all of them.
fn history_table(ui: &mut egui::Ui, history: &[rpar_curves::session::HistoryRow]) {
    egui::Grid::new("history").striped(true).show(ui, |ui| {
        for h in ["phase", "it", "SSE mm²", "α", "β", "γ"] {
            ui.strong(h);
        }
        ui.end_row();
        for r in history.iter().rev().take(8).rev() {
            ui.label(if r.phase == "evidence" {
                "evid."
            } else {
                "repar."
            });
            ui.label(format!("{}", r.iteration));
            ui.label(format!("{:.1}", r.sse * 1e6));
            ui.label(format!("{:.2e}", r.alpha));
            ui.label(format!("{:.2e}", r.beta));
            ui.label(format!("{:.1}", r.gamma));
            ui.end_row();
        }
    });
    let points: Vec<[f64; 2]> = history
        .iter()
        .enumerate()
        .map(|(i, r)| [i as f64, (r.sse * 1e6).max(1e-9).log10()])
        .collect();
    Plot::new("sse")
        .height(90.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .y_axis_label("log₁₀ SSE mm²")
        .show(ui, |p| p.line(Line::new("SSE", points)));
}

/// The learned curve's figures and the traces left out.
fn learned_summary(ui: &mut egui::Ui, l: &LearnedPath) {
    let r = &l.report;
    ui.colored_label(
        GREEN,
        format!(
            "learned from {} points: {} hidden units, noise σ {:.2} mm",
            r.points,
            r.hidden,
            r.noise_sd * 1e3
        ),
    );
    ui.monospace(format!(
        "α {:.3e}  β {:.3e}\nγ {:.1}  log evidence {:.1}\nlength {:.0} mm",
        r.alpha,
        r.beta,
        r.gamma,
        r.log_evidence,
        l.curve.length() * 1e3
    ));
    for rej in &r.rejected {
        ui.colored_label(RED, format!("demo {} left out: {}", rej.demo, rej.reason));
    }
}

/// The start frame from the probe (§4.3, Fig. 13) and the follower's settings.
pub(crate) fn orient_panel(ui: &mut egui::Ui, c: &mut CurveTools) {
    let (_, _, _, _, _, geometry, _, _) = state(c);
    ui.label(
        "Hold the probe tip beside the start of the curve: its projection onto the plane \
         normal to the curve sets the X axis, the curve sets Y. The cone shows the tool's \
         principal axis that results.",
    );
    if let (Some(g), Some(tip)) = (geometry, c.probe.tip.filter(|_| c.probe.live())) {
        let d = tip - g.points[0];
        let along = d.dot(&g.tangents[0]);
        let off = (d - g.tangents[0] * along).norm();
        ui.label(format!(
            "probe tip {:.0} mm off the curve axis at the start",
            off * 1e3
        ));
    } else {
        ui.colored_label(
            egui::Color32::GRAY,
            "the probe is not seen: bring it into view to set the orientation",
        );
    }
    if ui.button("Set the start orientation").clicked() {
        c.command.write(CurveCommand::SetOrientation);
    }
    if c.current.orientation.is_some() {
        ui.colored_label(GREEN, "start orientation set");
    }
    message(ui, &c.demos.message);
    ui.separator();
    follow_settings(ui, c);
}

fn follow_settings(ui: &mut egui::Ui, c: &mut CurveTools) {
    let mut edited = c.settings.clone();
    let s = &mut edited;
    egui::Grid::new("follow").show(ui, |ui| {
        let mut spacing = s.spacing * 1e3;
        ui.label("sample spacing");
        if ui
            .add(
                egui::DragValue::new(&mut spacing)
                    .range(0.5..=50.0)
                    .suffix(" mm"),
            )
            .changed()
        {
            s.spacing = spacing * 1e-3;
        }
        ui.end_row();
        let mut speed = s.follow.speed * 1e3;
        ui.label("tool speed");
        if ui
            .add(
                egui::DragValue::new(&mut speed)
                    .range(1.0..=500.0)
                    .suffix(" mm/s"),
            )
            .changed()
        {
            s.follow.speed = speed * 1e-3;
        }
        ui.end_row();
        let mut roll = s.follow.roll_step.to_degrees();
        ui.label("roll search step");
        if ui
            .add(
                egui::DragValue::new(&mut roll)
                    .range(1.0..=90.0)
                    .suffix("°"),
            )
            .changed()
        {
            s.follow.roll_step = roll.to_radians();
        }
        ui.end_row();
    });
    if edited != *c.settings {
        c.set_settings.write(SetCurveSettings(edited));
    }
}

/// Following: run, progress, the result and where it failed.
pub(crate) fn follow_panel(ui: &mut egui::Ui, c: &mut CurveTools) {
    let (progress, _, following, _, _, geometry, followed, failed) = state(c);
    let n = geometry.map_or(0, |g| g.points.len());
    let failure = first_failure(followed, failed);
    let followed = followed.cloned();
    let failed = failed.cloned();
    let progress = progress.cloned();
    follow_settings(ui, c);
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!following, egui::Button::new("Follow the curve"))
            .clicked()
        {
            c.command.write(CurveCommand::Follow);
        }
        if following && ui.button("Cancel").clicked() {
            c.command.write(CurveCommand::Cancel);
        }
    });
    if following && let Some(p) = progress {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(format!(
                "trying roll {:.0}° ({} so far)",
                p.best.to_degrees(),
                p.iteration + 1
            ));
        });
    }
    if let Some(f) = &followed {
        ui.colored_label(
            GREEN,
            format!(
                "followed: {} samples, inside the CFV all along, roll {:.0}°, {:.1} s",
                f.outcome.q.len(),
                f.outcome.roll.to_degrees(),
                f.outcome.t.last().copied().unwrap_or(0.0)
            ),
        );
    }
    if let Some(CurveFailed::Follow(e)) = &failed {
        ui.colored_label(RED, e.to_string());
    }
    if let Some((fail, roll, fixed)) = failure {
        let why = match &fail.reason {
            rpar_core::follow::FollowFailReason::Unreachable { message } => message.clone(),
            rpar_core::follow::FollowFailReason::BranchFlip { joint, jump } => {
                format!("joint {joint} would flip by {:.0}°", jump.to_degrees())
            }
            rpar_core::follow::FollowFailReason::Invalid { message } => message.clone(),
        };
        ui.colored_label(
            RED,
            format!(
                "at roll {:.0}° it fails at sample {}/{n} (s = {:.0} mm, marked on the curve): {why}",
                roll.to_degrees(),
                fail.index + 1,
                fail.s * 1e3
            ),
        );
        if let Some(r) = fixed {
            ui.colored_label(GREEN, format!("a roll of {:.0}° fixes it", r.to_degrees()));
        }
    }
}
