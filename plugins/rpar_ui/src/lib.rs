//! The egui panels of the AR view: tracking status (source, fps, each marker seen, stale or
//! lost, the frozen-world warning), the robot chooser, the joints against their limits with the
//! teaching state, the probe, and labels on the markers. Runs in `EguiPrimaryContextPass`; it
//! also tells 3D interaction whether the pointer is over a panel.

use bevy::camera::RenderTarget;
use bevy::camera::visibility::RenderLayers;
use bevy::prelude::*;
use bevy_egui::{
    EguiContexts, EguiGlobalSettings, EguiPrimaryContextPass, PrimaryEguiContext, egui,
};
use rpar_camera::projection::world_to_pixel;
use rpar_camera::{ArCamera, CameraStatus, IntrinsicProjection, Intrinsics, OffscreenTarget};
use rpar_core::teach::TeachState;
use rpar_core::tracking::MarkerStatus;
use rpar_markers::{Marker, MarkerState, MouseProbe, ProbeState, WorldState};
use rpar_robot::{JointState, ProbeTool, Robot, RobotLibrary, RobotStatus, SelectRobot};
use rpar_schedule::PointerCaptured;

/// Width of the status panel (logical px).
pub const PANEL_WIDTH: f32 = 250.0;

/// Where the panels are, so the AR view can use the rest.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PanelLayout {
    /// Width the left panel took (logical px).
    pub panel_width: f32,
}

/// The UI plugin (needs `EguiPlugin`).
pub struct UiPlugin;

impl Plugin for UiPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(EguiGlobalSettings {
            auto_create_primary_context: false,
            ..default()
        })
        .init_resource::<PointerCaptured>()
        .init_resource::<PanelLayout>()
        .add_systems(Startup, spawn_ui_camera)
        .add_systems(
            EguiPrimaryContextPass,
            (status_panel, fit_view, marker_labels).chain(),
        );
    }
}

/// The camera the panels are drawn by: over the whole target, after the AR view, drawing no
/// 3D layer of its own.
fn spawn_ui_camera(mut commands: Commands, offscreen: Option<Res<OffscreenTarget>>) {
    let mut e = commands.spawn((
        Name::new("ui camera"),
        Camera2d,
        Camera {
            order: 1,
            clear_color: ClearColorConfig::None,
            ..default()
        },
        RenderLayers::none(),
        PrimaryEguiContext,
    ));
    if let Some(t) = offscreen {
        e.insert(RenderTarget::Image(t.0.clone().into()));
    }
}

fn status_text(s: &MarkerStatus) -> (String, egui::Color32) {
    match s {
        MarkerStatus::Seen => ("seen".into(), egui::Color32::from_rgb(60, 200, 90)),
        MarkerStatus::Stale { age } => (
            format!("stale {:.0} ms", age * 1e3),
            egui::Color32::from_rgb(240, 170, 30),
        ),
        MarkerStatus::Lost { age } => (
            format!("lost {age:.1} s"),
            egui::Color32::from_rgb(235, 60, 50),
        ),
        MarkerStatus::Unseen => ("not seen".into(), egui::Color32::GRAY),
    }
}

fn teach_text(s: &TeachState) -> (String, egui::Color32) {
    match s {
        TeachState::Tracking => ("on target".into(), egui::Color32::from_rgb(60, 200, 90)),
        TeachState::AtLimit { joint } => (
            format!("on target, joint {joint} at its limit"),
            egui::Color32::from_rgb(240, 170, 30),
        ),
        TeachState::Approaching {
            position_error,
            angle_error,
            damped,
        } => (
            format!(
                "{} {:.1} mm / {:.1}° to go",
                if *damped {
                    "damped near singularity,"
                } else {
                    "moving,"
                },
                position_error * 1e3,
                angle_error.to_degrees()
            ),
            egui::Color32::from_rgb(170, 130, 250),
        ),
        TeachState::OutOfReach { message } | TeachState::PastLimit { message } => (
            format!("refused: {message}"),
            egui::Color32::from_rgb(235, 60, 50),
        ),
    }
}

/// The left panel.
fn status_panel(
    mut contexts: EguiContexts,
    camera: Res<CameraStatus>,
    world: Res<WorldState>,
    probe: Res<ProbeState>,
    mouse: Res<MouseProbe>,
    mut tool: Option<ResMut<ProbeTool>>,
    markers: Query<(&Marker, &MarkerState)>,
    robots: Query<(&Robot, &JointState, &RobotStatus)>,
    library: Option<Res<RobotLibrary>>,
    mut select: MessageWriter<SelectRobot>,
    mut captured: ResMut<PointerCaptured>,
    mut layout: ResMut<PanelLayout>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut root = egui::Ui::new(
        ctx.clone(),
        "rpar_root".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    let panel =
        egui::Panel::left("rpar_status")
            .resizable(false)
            .exact_size(PANEL_WIDTH)
            .show(&mut root, |ui| {
                ui.heading("rpar");
                ui.separator();
                ui.strong("Tracking");
                ui.label(format!(
                    "{} · {:.0} fps · detect {:.1} ms",
                    camera.source, camera.fps, camera.detect_ms
                ));
                if let Some(e) = &camera.error {
                    ui.colored_label(egui::Color32::from_rgb(235, 60, 50), format!("camera: {e}"));
                } else if camera.ended {
                    ui.label("the source has ended");
                }
                if world.base_frozen {
                    ui.colored_label(
                        egui::Color32::from_rgb(235, 60, 50),
                        "Base marker B not seen: the world is frozen",
                    );
                }
                let mut list: Vec<_> = markers.iter().collect();
                list.sort_by_key(|(m, _)| m.id);
                egui::Grid::new("markers").striped(true).show(ui, |ui| {
                    for (m, s) in list {
                        ui.label(format!("{} {:?}", m.id, m.role).to_lowercase());
                        let (t, c) = status_text(&s.status);
                        ui.colored_label(c, t);
                        ui.end_row();
                    }
                });
                ui.separator();
                ui.strong("Robot");
                for (robot, joints, status) in &robots {
                    if let Some(lib) = &library {
                        let mut chosen = robot.model.name.clone();
                        egui::ComboBox::from_id_salt("robot_choice")
                            .selected_text(&robot.model.title)
                            .show_ui(ui, |ui| {
                                for r in &lib.robots {
                                    ui.selectable_value(&mut chosen, r.name.clone(), &r.title);
                                }
                            });
                        if chosen != robot.model.name {
                            select.write(SelectRobot(chosen));
                        }
                    }
                    let (t, c) = teach_text(&status.state);
                    ui.colored_label(c, t);
                    egui::Grid::new("joints").show(ui, |ui| {
                        for (i, link) in robot.model.links.iter().enumerate() {
                            let (lo, hi) = link.limits;
                            let v = joints.q[i];
                            let frac = ((v - lo) / (hi - lo)).clamp(0.0, 1.0) as f32;
                            ui.label(format!("q{}", i + 1));
                            ui.monospace(format!("{:7.1}°", v.to_degrees()));
                            let near = !(0.02..=0.98).contains(&frac);
                            ui.add(egui::ProgressBar::new(frac).desired_width(90.0).fill(
                                if near {
                                    egui::Color32::from_rgb(240, 170, 30)
                                } else {
                                    egui::Color32::from_rgb(70, 110, 170)
                                },
                            ))
                            .on_hover_text(format!(
                                "{:.0}° … {:.0}°",
                                lo.to_degrees(),
                                hi.to_degrees()
                            ));
                            ui.end_row();
                        }
                    });
                }
                ui.separator();
                ui.strong("Probe");
                let (t, c) = status_text(&probe.status);
                ui.colored_label(c, t);
                if let Some(tip) = probe.tip {
                    ui.monospace(format!("tip {:6.3} {:6.3} {:6.3} m", tip.x, tip.y, tip.z));
                }
                if let Some(tool) = tool.as_mut() {
                    ui.checkbox(&mut tool.drive, "probe drives the robot");
                }
                if mouse.enabled {
                    ui.small(
                        "Mouse probe: left-drag moves the tip, wheel or PgUp/PgDn for depth, \
                     Q/E W/S A/D turn it, Shift is fine, Home resets.",
                    );
                }
            });
    layout.panel_width = panel.response.rect.width();
    captured.set_if_neq(PointerCaptured {
        pointer: ctx.egui_wants_pointer_input() || ctx.is_pointer_over_egui(),
        keyboard: ctx.egui_wants_keyboard_input(),
    });
    Ok(())
}

/// Marker ids drawn next to the markers in the image.
fn marker_labels(
    mut contexts: EguiContexts,
    k: Option<Res<Intrinsics>>,
    cameras: Query<(&Projection, &GlobalTransform, &Camera), With<ArCamera>>,
    markers: Query<(&Marker, &MarkerState, &GlobalTransform)>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let Some(k) = k else { return Ok(()) };
    let Ok((Projection::Custom(proj), cam_tf, camera)) = cameras.single() else {
        return Ok(());
    };
    let Some(proj) = proj.get::<IntrinsicProjection>() else {
        return Ok(());
    };
    let Some(rect) = camera.logical_viewport_rect() else {
        return Ok(());
    };
    let scale = rect.width() / k.width as f32;
    let painter = ctx.layer_painter(egui::LayerId::background());
    for (m, s, tf) in &markers {
        if s.base_t_marker.is_none() {
            continue;
        }
        let corner = tf.transform_point(Vec3::new(m.size as f32 / 2.0, m.size as f32 / 2.0, 0.0));
        if let Some([u, v]) = world_to_pixel(proj, cam_tf, corner) {
            let (text, color) = status_text(&s.status);
            painter.text(
                egui::pos2(
                    rect.min.x + (u as f32 + 0.5) * scale + 4.0,
                    rect.min.y + (v as f32 + 0.5) * scale - 4.0,
                ),
                egui::Align2::LEFT_BOTTOM,
                format!("{} {:?} · {text}", m.id, m.role).to_lowercase(),
                egui::FontId::proportional(13.0),
                color,
            );
        }
    }
    Ok(())
}

/// Fits the AR view into the space the panels leave, keeping the image's aspect ratio.
fn fit_view(
    mut contexts: EguiContexts,
    k: Option<Res<Intrinsics>>,
    layout: Res<PanelLayout>,
    mut cameras: Query<&mut Camera, With<ArCamera>>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let Some(k) = k else { return Ok(()) };
    let mut rect = ctx.viewport_rect();
    rect.min.x += layout.panel_width;
    let ppp = ctx.pixels_per_point();
    let (w, h) = (k.width as f32, k.height as f32);
    let s = (rect.width() / w).min(rect.height() / h).max(0.01);
    let size = egui::vec2(w * s, h * s);
    let min = rect.center() - size / 2.0;
    let viewport = bevy::camera::Viewport {
        physical_position: UVec2::new((min.x * ppp).round() as u32, (min.y * ppp).round() as u32),
        physical_size: UVec2::new(
            ((size.x * ppp).round() as u32).max(1),
            ((size.y * ppp).round() as u32).max(1),
        ),
        ..default()
    };
    for mut cam in &mut cameras {
        let same = cam.viewport.as_ref().is_some_and(|v| {
            v.physical_position == viewport.physical_position
                && v.physical_size == viewport.physical_size
        });
        if !same {
            cam.viewport = Some(viewport.clone());
        }
    }
    Ok(())
}
