//! The trajectory viewer under the image while a path is loaded: joint angle profiles (as in
//! Fig. 19), gravity torques and the cumulative effort against time, each with a cursor at the
//! playback time. Clicking or dragging in a plot scrubs the playback.

use bevy::prelude::*;
use bevy_egui::{EguiContexts, egui};
use egui_plot::{Legend, Line, Plot, VLine};
use rpar_robot::{Playback, PlaybackCommand, Trajectory};

use crate::{PLOTS_HEIGHT, PanelLayout, root_ui};

/// One colour a joint, for as many joints as an arm can have.
const JOINT_COLORS: [egui::Color32; rpar_core::joints::MAX_DOF] = [
    egui::Color32::from_rgb(230, 80, 70),
    egui::Color32::from_rgb(240, 160, 40),
    egui::Color32::from_rgb(90, 200, 90),
    egui::Color32::from_rgb(70, 170, 230),
    egui::Color32::from_rgb(150, 110, 230),
    egui::Color32::from_rgb(220, 100, 200),
    egui::Color32::from_rgb(200, 200, 200),
];

/// One line of a plot: its name, colour and points.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend's name.
    pub name: String,
    /// Its colour.
    pub color: egui::Color32,
    /// `[t, value]` at each sample.
    pub points: Vec<[f64; 2]>,
}

/// The joint plot's lines (degrees) and the torque plot's (N·m): one a joint of the robot,
/// whatever its count, each in its own colour.
pub fn joint_series(tr: &Trajectory) -> (Vec<Series>, Vec<Series>) {
    let dof = tr.q.first().map_or(0, |q| q.len());
    let line = |name: String, j: usize, f: &dyn Fn(usize) -> f64| Series {
        name,
        color: JOINT_COLORS[j % JOINT_COLORS.len()],
        points: (0..tr.t.len()).map(|i| [tr.t[i], f(i)]).collect(),
    };
    let joints = (0..dof)
        .map(|j| line(format!("q{}", j + 1), j, &|i| tr.q[i][j].to_degrees()))
        .collect();
    let torques = (0..dof)
        .map(|j| line(format!("τ{}", j + 1), j, &|i| tr.torque[i][j]))
        .collect();
    (joints, torques)
}

pub(crate) fn plots_panel(
    mut contexts: EguiContexts,
    playback: Res<Playback>,
    paths: Query<&Trajectory>,
    mut layout: ResMut<PanelLayout>,
    mut seek: MessageWriter<PlaybackCommand>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let Some(tr) = playback.source.and_then(|e| paths.get(e).ok()) else {
        layout.plots_height = 0.0;
        return Ok(());
    };
    let mut rect = ctx.viewport_rect();
    rect.min.x += layout.panel_width;
    rect.max.x -= layout.tools_width;
    let mut root = root_ui(ctx, "rpar_bottom", rect);
    let now = playback.time;
    let mut target = None;
    let panel = egui::Panel::bottom("rpar_plots")
        .resizable(false)
        .exact_size(PLOTS_HEIGHT)
        .show(&mut root, |ui| {
            let w = (ui.available_width() - 16.0) / 3.0;
            let h = PLOTS_HEIGHT - 12.0;
            ui.horizontal(|ui| {
                let series = |f: &dyn Fn(usize) -> f64| -> Vec<[f64; 2]> {
                    (0..tr.t.len()).map(|i| [tr.t[i], f(i)]).collect()
                };
                let plot = |id: &str, y: &str| {
                    Plot::new(id.to_string())
                        .width(w)
                        .height(h)
                        .legend(Legend::default())
                        .allow_drag(false)
                        .allow_zoom(false)
                        .allow_scroll(false)
                        .x_axis_label("t (s)")
                        .y_axis_label(y.to_string())
                };
                let (joints, torques) = joint_series(tr);
                let r = plot("joints", "joint (°)").show(ui, |p| {
                    for s in joints {
                        p.line(Line::new(s.name, s.points).color(s.color));
                    }
                    p.vline(VLine::new("now", now).color(egui::Color32::WHITE));
                    p.pointer_coordinate()
                });
                if r.response.clicked() || r.response.dragged() {
                    target = r.inner.map(|c| c.x);
                }
                let r = plot("torque", "gravity τ (N·m)").show(ui, |p| {
                    for s in torques {
                        p.line(Line::new(s.name, s.points).color(s.color));
                    }
                    p.vline(VLine::new("now", now).color(egui::Color32::WHITE));
                    p.pointer_coordinate()
                });
                if r.response.clicked() || r.response.dragged() {
                    target = r.inner.map(|c| c.x);
                }
                let r = plot("effort", "effort (J)").show(ui, |p| {
                    let pts = series(&|i| tr.effort[i]);
                    p.line(Line::new("∫|τ·dq|", pts).color(egui::Color32::from_rgb(240, 200, 60)));
                    p.vline(VLine::new("now", now).color(egui::Color32::WHITE));
                    p.pointer_coordinate()
                });
                if r.response.clicked() || r.response.dragged() {
                    target = r.inner.map(|c| c.x);
                }
            });
        });
    layout.plots_height = panel.response.rect.height();
    if let Some(t) = target {
        seek.write(PlaybackCommand::Seek(t.clamp(0.0, tr.duration())));
    }
    Ok(())
}
