//! The right-hand panel: the tools of the current workflow step. Robot (joint sliders with
//! limits, Cartesian jogging in the base or tool frame, gravity torque bars), CFV (radius and
//! margins of eq. (3), paint and erase, undo, clear, save, load, quality), selection of
//! configurations, the planner with its live progress and cancel, and playback.

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_egui::egui;
use rpar_cfv::{Brush, CfvCommand, CfvStatus, CfvVolume};
use rpar_markers::{Erase, LatchProbeAction, Paint, ProbeAction};
use rpar_planner::{
    CurrentPlan, JobProgress, PlanCommand, PlanFailed, PlanJob, PlannedPath, PlannerSettings, Role,
    SelectCommand, Selection, SetPlannerSettings,
};
use rpar_robot::{
    DriveByProbe, Jog, JogFrame, JointState, Playback, PlaybackCommand, ProbeTool, RegisterCommand,
    Robot, RobotLibrary, RobotRegistration, RobotStatus, SelectRobot, SetJoints, Trajectory,
    VolumeCheck,
};
use rpar_schedule::{Navigate, Notice, SessionCommand, Step};

use crate::planner::{PlannerAction, PlannerView, planner_controls};
use crate::{GREEN, RED, UiState, teach_text};

/// What the robot, CFV, selection, planner and playback tools read, and the messages they send:
/// the panels write no other plugin's state.
#[derive(SystemParam)]
pub(crate) struct Tools<'w, 's> {
    pub robots: Query<
        'w,
        's,
        (
            &'static Robot,
            &'static JointState,
            &'static RobotStatus,
            &'static VolumeCheck,
        ),
    >,
    pub library: Option<Res<'w, RobotLibrary>>,
    pub comparison: Option<Res<'w, rpar_compare::Comparison>>,
    pub compare: MessageWriter<'w, rpar_compare::CompareCommand>,
    pub tool: Option<Res<'w, ProbeTool>>,
    pub drive: MessageWriter<'w, DriveByProbe>,
    pub select_robot: MessageWriter<'w, SelectRobot>,
    pub set_joints: MessageWriter<'w, SetJoints>,
    pub jog: MessageWriter<'w, Jog>,
    pub volume: Res<'w, CfvVolume>,
    pub brush: Res<'w, Brush>,
    pub painting: Res<'w, ProbeAction<Paint>>,
    pub erasing: Res<'w, ProbeAction<Erase>>,
    pub latch_paint: MessageWriter<'w, LatchProbeAction<Paint>>,
    pub latch_erase: MessageWriter<'w, LatchProbeAction<Erase>>,
    pub cfv_status: Res<'w, CfvStatus>,
    pub cfv: MessageWriter<'w, CfvCommand>,
    pub margin: Res<'w, rpar_markers::TrackingErrorMeasurement>,
    pub measure: MessageWriter<'w, rpar_markers::MeasureTrackingError>,
    pub probe: Res<'w, rpar_markers::ProbeState>,
    pub world_state: Res<'w, rpar_markers::WorldState>,
    pub selection: Res<'w, Selection>,
    pub select: MessageWriter<'w, SelectCommand>,
    pub planner: Res<'w, PlannerSettings>,
    pub set_planner: MessageWriter<'w, SetPlannerSettings>,
    pub plan: MessageWriter<'w, PlanCommand>,
    pub current_plan: Res<'w, CurrentPlan>,
    pub plans: Query<
        'w,
        's,
        (
            Option<&'static JobProgress>,
            Has<PlanJob>,
            Option<&'static PlannedPath>,
            Option<&'static PlanFailed>,
        ),
    >,
    pub playback: Res<'w, Playback>,
    pub play: MessageWriter<'w, PlaybackCommand>,
    pub paths: Query<'w, 's, &'static Trajectory>,
    pub navigate: MessageWriter<'w, Navigate>,
    pub session: MessageWriter<'w, SessionCommand>,
    pub registration: Res<'w, RobotRegistration>,
    pub register: MessageWriter<'w, RegisterCommand>,
    pub markers: Query<
        'w,
        's,
        (
            &'static rpar_markers::Marker,
            &'static rpar_markers::MarkerState,
        ),
    >,
    pub link: Option<Res<'w, rpar_link::RobotLink>>,
    pub link_cmd: Option<MessageWriter<'w, rpar_link::LinkCommand>>,
}

pub(crate) fn message(ui: &mut egui::Ui, m: &Option<Notice>) {
    crate::outcome_line(ui, m.as_ref());
}

/// Where the robot's configuration stands against the CFV.
fn volume_line(ui: &mut egui::Ui, check: &VolumeCheck) {
    match &check.0 {
        None => ui.colored_label(egui::Color32::GRAY, "no CFV yet: nothing is checked"),
        Some(Ok(())) => ui.colored_label(GREEN, "inside the CFV: valid"),
        Some(Err(why)) => ui.colored_label(RED, format!("outside: {why}")),
    };
}

/// The robot panel: chooser, state, sliders, jogging, gravity torques.
pub(crate) fn robot_panel(ui: &mut egui::Ui, t: &mut Tools, state: &mut UiState) {
    let Some((robot, joints, status, check)) = t.robots.iter().next() else {
        ui.label("no robot");
        return;
    };
    let model = &robot.model;
    if let Some(lib) = &t.library {
        let mut chosen = model.name.clone();
        egui::ComboBox::from_id_salt("robot_choice")
            .selected_text(&model.title)
            .show_ui(ui, |ui| {
                for r in &lib.robots {
                    ui.selectable_value(&mut chosen, r.name.clone(), &r.title);
                }
            });
        if chosen != model.name {
            t.select_robot.write(SelectRobot(chosen));
        }
    }
    // What loading the robot's description warned about (missing meshes, missing inertials).
    for w in &model.warnings {
        ui.colored_label(egui::Color32::from_rgb(240, 170, 60), w);
    }
    let (text, c) = teach_text(&status.state);
    ui.colored_label(c, text);
    volume_line(ui, check);
    if let Some(tool) = t.tool.as_ref() {
        let mut drive = tool.drive;
        if ui
            .checkbox(&mut drive, "the probe drives the robot")
            .changed()
        {
            t.drive.write(DriveByProbe(drive));
        }
    }
    ui.separator();
    if let Some(q) = joint_sliders(ui, model, &joints.q) {
        t.set_joints.write(SetJoints(q));
    }
    ui.separator();
    for jog in jog_buttons(ui, state) {
        t.jog.write(jog);
    }
    pose_and_torque(ui, model, &joints.q);
    ui.separator();
    let (dof, q) = (model.dof(), joints.q);
    let model = model.clone();
    robot_link(ui, t, state, &model, q);
    register_tool(ui, t, state, dof, q);
}

/// The wrist marker (role `wrist`): its pose in B and status.
fn wrist_marker(
    t: &Tools,
) -> Option<(
    Option<rpar_core::pose::Pose>,
    rpar_core::tracking::MarkerStatus,
)> {
    t.markers
        .iter()
        .find(|(m, _)| m.role == rpar_core::tracking::MarkerRole::Wrist)
        .map(|(_, s)| (s.base_t_marker, s.status))
}

/// The robot link section, when the app has the link plugin.
fn robot_link(
    ui: &mut egui::Ui,
    t: &mut Tools,
    state: &mut UiState,
    model: &rpar_core::RobotModel,
    q: rpar_core::Joints,
) {
    let Some(link) = t.link.as_ref() else { return };
    let view = crate::link::LinkView {
        link,
        robot: model,
        q,
        wrist: wrist_marker(t),
        marker_in_flange: t.registration.accepted.as_ref().map(|r| r.marker_in_flange),
        now: rpar_link::now_unix(),
    };
    let (cmds, reg) = crate::link::link_section(ui, &view, &mut state.link);
    if let Some(w) = t.link_cmd.as_mut() {
        for c in cmds {
            w.write(c);
        }
    }
    for r in reg {
        t.register.write(r);
    }
}

/// "Send to robot" under the playback, for the current plan.
pub(crate) fn send_to_robot(ui: &mut egui::Ui, t: &mut Tools, state: &mut UiState) {
    let (Some(link), Some(entity)) = (t.link.as_ref(), t.current_plan.0) else {
        return;
    };
    let (Some((robot, _, _, _)), Ok(path)) = (t.robots.iter().next(), t.paths.get(entity)) else {
        return;
    };
    let refusal = if state.link.confirming {
        let registered = t.registration.accepted.is_some() || t.registration.recorded.is_some();
        let v = rpar_core::validity::Validator::new(
            &robot.model,
            &t.volume.0,
            &[],
            rpar_core::validity::CheckSettings::default(),
        );
        rpar_link::path_refusal(registered, &v, &path.t, &path.q)
    } else {
        None
    };
    let view = crate::link::SendView {
        link,
        robot: &robot.model,
        name: &path.name,
        t: &path.t,
        q: &path.q,
        refusal,
    };
    let cmds = crate::link::send_section(ui, &view, &mut state.link);
    if let Some(w) = t.link_cmd.as_mut() {
        for c in cmds {
            w.write(c);
        }
    }
}

/// The joint sliders, with the limits; the joints when the user moved one.
fn joint_sliders(
    ui: &mut egui::Ui,
    model: &rpar_core::RobotModel,
    q0: &rpar_core::Joints,
) -> Option<rpar_core::Joints> {
    ui.strong("Joints");
    let mut q = *q0;
    let mut moved = false;
    for (i, link) in model.links.iter().enumerate() {
        let (lo, hi) = (link.limits.0.to_degrees(), link.limits.1.to_degrees());
        let old = q[i].to_degrees();
        let mut deg = old;
        let near = (deg - lo).min(hi - deg) < 0.02 * (hi - lo);
        let r = ui.add(
            egui::Slider::new(&mut deg, lo..=hi)
                .text(format!("q{}", i + 1))
                .suffix("°")
                .fixed_decimals(1),
        );
        if near {
            r.clone().highlight();
        }
        // The slider also "changes" when it rounds the value it shows: only the user's moves
        // count.
        let touched = r.dragged() || r.clicked() || r.has_focus() || r.drag_stopped();
        if r.changed() && touched && (deg - old).abs() > 1e-6 {
            q[i] = deg.to_radians();
            moved = true;
        }
    }
    moved.then_some(q)
}

/// Cartesian jogging in the base or tool frame, like a teach pendant: the jogs clicked.
fn jog_buttons(ui: &mut egui::Ui, state: &mut UiState) -> Vec<Jog> {
    let mut out = Vec::new();
    ui.strong("Jog the tool");
    ui.horizontal(|ui| {
        ui.radio_value(&mut state.jog_frame, JogFrame::Base, "base B");
        ui.radio_value(&mut state.jog_frame, JogFrame::Tool, "tool");
    });
    ui.horizontal(|ui| {
        ui.add(
            egui::DragValue::new(&mut state.jog_mm)
                .range(0.1..=100.0)
                .suffix(" mm"),
        );
        ui.add(
            egui::DragValue::new(&mut state.jog_deg)
                .range(0.1..=45.0)
                .suffix("°"),
        );
    });
    for row in [0usize, 3] {
        ui.horizontal(|ui| {
            ui.spacing_mut().item_spacing.x = 3.0;
            for axis in row..row + 3 {
                let name = ["X", "Y", "Z", "RX", "RY", "RZ"][axis];
                let amount = if axis < 3 {
                    state.jog_mm * 1e-3
                } else {
                    state.jog_deg.to_radians()
                };
                ui.monospace(format!("{name:>2}"));
                for sign in [-1.0, 1.0] {
                    let label = if sign < 0.0 { "−" } else { "+" };
                    if ui
                        .small_button(label)
                        .on_hover_text(format!("{name} {label}"))
                        .clicked()
                    {
                        out.push(Jog {
                            frame: state.jog_frame,
                            axis,
                            amount: sign * amount,
                        });
                    }
                }
                ui.add_space(6.0);
            }
        });
    }
    out
}

/// The tool pose at `q` and the gravity torque bars.
fn pose_and_torque(ui: &mut egui::Ui, model: &rpar_core::RobotModel, q: &rpar_core::Joints) {
    let pose = model.fk(q);
    let p = pose.translation.vector * 1e3;
    let (r, pi, y) = pose.rotation.euler_angles();
    ui.monospace(format!("xyz {:7.1} {:7.1} {:7.1} mm", p.x, p.y, p.z));
    ui.monospace(format!(
        "rpy {:7.1} {:7.1} {:7.1} °",
        r.to_degrees(),
        pi.to_degrees(),
        y.to_degrees()
    ));
    ui.separator();
    ui.strong("Gravity torque");
    let tau = model.gravity_torque(q);
    let max = tau.amax().max(1e-9);
    let limits = model.effort_limits();
    egui::Grid::new("torque").show(ui, |ui| {
        for (i, (v, limit)) in tau.iter().zip(&limits).enumerate() {
            ui.label(format!("τ{}", i + 1));
            // Against the joint's torque limit where the robot's data gives one, else against
            // the largest of the six.
            let (share, text) = match limit {
                Some(l) => (v.abs() / l, format!("{v:7.2} N·m of {l:.0}")),
                None => (v.abs() / max, format!("{v:7.2} N·m")),
            };
            ui.add(
                egui::ProgressBar::new(share.min(1.0) as f32)
                    .desired_width(140.0)
                    .text(text),
            );
            ui.end_row();
        }
    });
}

/// The "Register the robot" tool under the robot panel, with the flange marker's state.
fn register_tool(
    ui: &mut egui::Ui,
    t: &mut Tools,
    state: &mut UiState,
    dof: usize,
    q: rpar_core::Joints,
) {
    egui::CollapsingHeader::new("Register the robot")
        .default_open(!t.registration.pairs.is_empty())
        .show(ui, |ui| {
            let wrist = t
                .markers
                .iter()
                .find(|(m, _)| m.role == rpar_core::tracking::MarkerRole::Wrist)
                .map(|(m, s)| (m.id, s.base_t_marker, s.status));
            let view = crate::register::RegistrationView {
                dof,
                current_q: q,
                wrist,
                pairs: &t.registration.pairs,
                result: t.registration.result.as_ref(),
                message: t.registration.message.as_ref(),
            };
            let out = crate::register::registration_panel(
                ui,
                &view,
                &mut state.register_joints,
                &mut state.register_csv,
            );
            for c in out {
                t.register.write(c);
            }
        });
}

/// "Measure tracking error": the measurement's state drawn, its buttons sent to the markers
/// plugin, and a measured `b` taken into the brush.
fn measure_margin(ui: &mut egui::Ui, t: &mut Tools, brush: &mut Brush) {
    let view = crate::margin::MarginView {
        progress: t.margin.progress(),
        frames: t.margin.frames,
        result: t.margin.result.as_ref(),
        current: brush.margins.tracking,
        probe_live: t.probe.status == rpar_core::tracking::MarkerStatus::Seen
            && !t.world_state.base_frozen
            && t.world_state.camera_t_base.is_some(),
    };
    for a in crate::margin::margin_panel(ui, &view) {
        match a {
            crate::margin::MarginAction::Start => {
                t.measure.write(rpar_markers::MeasureTrackingError::Start);
            }
            crate::margin::MarginAction::Cancel => {
                t.measure.write(rpar_markers::MeasureTrackingError::Cancel);
            }
            crate::margin::MarginAction::Use(b) => brush.margins.tracking = b,
        }
    }
}

/// The CFV panel.
pub(crate) fn cfv_panel(ui: &mut egui::Ui, t: &mut Tools, state: &mut UiState) {
    ui.label(
        "Drag the probe's sphere through the free space. Hold Space (or tick paint) to add \
         spheres, X to erase. Samples are never interpolated (Fig. 9).",
    );
    let mut brush = *t.brush;
    let b = &mut brush;
    egui::Grid::new("brush").show(ui, |ui| {
        let row = |ui: &mut egui::Ui, label: &str, v: &mut f64, max: f64| {
            let mut x = *v * 1e3;
            ui.label(label);
            if ui
                .add(egui::DragValue::new(&mut x).range(0.0..=max).suffix(" mm"))
                .changed()
            {
                *v = x * 1e-3;
            }
            ui.end_row();
        };
        row(ui, "sphere r", &mut b.radius, 500.0);
        row(ui, "robot error", &mut b.margins.robot, 100.0);
        row(ui, "tracking error", &mut b.margins.tracking, 100.0);
        row(ui, "modelling error", &mut b.margins.modelling, 100.0);
        row(ui, "eraser", &mut b.erase_radius, 500.0);
    });
    if let Some(a) =
        crate::margin::robot_margin_offer(ui, t.registration.residuals_mm(), b.margins.robot)
    {
        b.margins.robot = a;
    }
    match b.virtual_radius() {
        Ok(r0) => ui.label(format!("virtual radius r0 = {:.1} mm (eq. 3)", r0 * 1e3)),
        Err(e) => ui.colored_label(RED, e.to_string()),
    };
    measure_margin(ui, t, &mut brush);
    if brush != *t.brush {
        t.cfv.write(CfvCommand::SetBrush(brush));
    }
    ui.horizontal(|ui| {
        let (mut paint, mut erase) = (t.painting.latched, t.erasing.latched);
        if ui.checkbox(&mut paint, "paint").changed() {
            t.latch_paint.write(LatchProbeAction::new(paint));
        }
        if ui.checkbox(&mut erase, "erase").changed() {
            t.latch_erase.write(LatchProbeAction::new(erase));
        }
        if t.painting.active {
            ui.colored_label(GREEN, "painting");
        } else if t.erasing.active {
            ui.colored_label(RED, "erasing");
        }
    });
    ui.label(format!("{} spheres", t.volume.0.len()));
    if let Some(s) = t.cfv_status.stroke {
        ui.label(format!(
            "stroke: {} samples, {} added, {} already covered",
            s.samples, s.added, s.skipped
        ));
    } else if let Some(s) = t.cfv_status.last_stroke {
        ui.label(format!(
            "last stroke: {} samples, {} added, {} already covered",
            s.samples, s.added, s.skipped
        ));
    }
    ui.horizontal(|ui| {
        if ui.button("Undo stroke").clicked() {
            t.cfv.write(CfvCommand::Undo);
        }
        if ui.button("Clear").clicked() {
            t.cfv.write(CfvCommand::Clear);
        }
        if ui
            .add_enabled(!t.cfv_status.measuring, egui::Button::new("Measure"))
            .clicked()
        {
            t.cfv.write(CfvCommand::Measure);
        }
    });
    ui.horizontal(|ui| {
        ui.add(egui::TextEdit::singleline(&mut state.cfv_path).desired_width(150.0));
        if ui.button("Save").clicked() {
            t.cfv.write(CfvCommand::Save(state.cfv_path.clone().into()));
        }
        if ui.button("Load").clicked() {
            t.cfv.write(CfvCommand::Load(state.cfv_path.clone().into()));
        }
    });
    message(ui, &t.cfv_status.message);
    if t.cfv_status.measuring {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label("measuring…");
        });
    }
    if let Some((n, q)) = &t.cfv_status.quality {
        let stale = *n != t.volume.0.len();
        ui.label(format!(
            "quality at {n} spheres{}:",
            if stale { " (volume changed since)" } else { "" }
        ));
        ui.monospace(format!(
            "union {:.2} L (± {:.2})\nbox fill {:.0} %  hull fill {:.0} %\nsphericity {:.2}",
            q.union_volume.estimate * 1e3,
            q.union_volume.error_bound * 1e3,
            q.bbox_fill * 100.0,
            q.hull_fill * 100.0,
            q.sphericity
        ));
    }
    ui.separator();
    ui.strong("The robot against the CFV");
    if let Some((_, _, _, check)) = t.robots.iter().next() {
        volume_line(ui, check);
    }
}

/// Selecting start, intermediate and goal configurations (§3.3).
pub(crate) fn selection_panel(ui: &mut egui::Ui, t: &mut Tools, state: &mut UiState) {
    ui.label(
        "Move the robot (probe, sliders or jog) to a configuration inside the CFV and take it. \
         Invalid configurations are refused with the reason.",
    );
    if let Some((_, _, _, check)) = t.robots.iter().next() {
        volume_line(ui, check);
    }
    ui.horizontal(|ui| {
        if ui.button("Set start").clicked() {
            t.select.write(SelectCommand::TakeCurrent(Role::Start));
        }
        if ui.button("Add via").clicked() {
            t.select
                .write(SelectCommand::TakeCurrent(Role::Intermediate));
        }
        if ui.button("Set goal").clicked() {
            t.select.write(SelectCommand::TakeCurrent(Role::Goal));
        }
    });
    message(ui, &t.selection.message);
    let deg = |q: &rpar_core::Joints| {
        q.iter()
            .map(|v| format!("{:.0}", v.to_degrees()))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut go = None;
    let mut remove = None;
    egui::Grid::new("selection").striped(true).show(ui, |ui| {
        let mut row = |ui: &mut egui::Ui, name: String, q: &rpar_core::Joints, i: Option<usize>| {
            ui.label(name);
            ui.monospace(deg(q));
            if ui
                .small_button("go")
                .on_hover_text("move the robot there")
                .clicked()
            {
                go = Some(*q);
            }
            if let Some(i) = i
                && ui.small_button("×").clicked()
            {
                remove = Some(i);
            }
            ui.end_row();
        };
        if let Some(q) = &t.selection.start {
            row(ui, "start".into(), q, None);
        }
        for (i, q) in t.selection.intermediates.iter().enumerate() {
            row(ui, format!("via {}", i + 1), q, Some(i));
        }
        if let Some(q) = &t.selection.goal {
            row(ui, "goal".into(), q, None);
        }
    });
    if let Some(q) = go {
        t.set_joints.write(SetJoints(q));
    }
    if let Some(i) = remove {
        t.select.write(SelectCommand::RemoveIntermediate(i));
    }
    if t.selection.count() > 0 && ui.button("Clear selection").clicked() {
        t.select.write(SelectCommand::Clear);
    }
    ui.separator();
    egui::CollapsingHeader::new("Move the robot")
        .default_open(true)
        .show(ui, |ui| robot_panel(ui, t, state));
}

pub(crate) fn planner_panel(ui: &mut egui::Ui, t: &mut Tools, state: &mut UiState) {
    let (progress, running, planned, failed) = t
        .current_plan
        .0
        .and_then(|e| t.plans.get(e).ok())
        .unwrap_or((None, false, None, None));
    let selection_error = match &t.selection.message {
        Some(Notice::Failed(e)) => Some(e.as_str()),
        _ => None,
    };
    let ready = if t.volume.0.is_empty() {
        Err("paint the CFV first: the planner searches inside it".to_string())
    } else if t.selection.configurations().is_none() {
        Err("select a start and a goal configuration first".to_string())
    } else {
        Ok(())
    };
    let view = PlannerView {
        settings: &t.planner.0,
        running,
        ready,
        progress,
        failed: failed.map(|f| (f.leg, f.error.to_string())),
        selection_error,
    };
    for a in planner_controls(ui, &view) {
        match a {
            PlannerAction::Settings(s) => {
                t.set_planner.write(SetPlannerSettings(s));
            }
            PlannerAction::Plan => {
                t.plan.write(PlanCommand::Start);
            }
            PlannerAction::Cancel => {
                t.plan.write(PlanCommand::Cancel);
            }
        }
    }
    if let Some(p) = planned {
        let plan = &p.plan;
        ui.colored_label(
            GREEN,
            format!(
                "{}: {} leg{}, {} waypoints, {:.2} s of motion, effort {:.2} J",
                plan.planner,
                plan.legs.len(),
                if plan.legs.len() == 1 { "" } else { "s" },
                plan.waypoints.len(),
                plan.timed.duration,
                plan.effort.effort
            ),
        );
        crate::planner::leg_table(ui, plan);
        if ui.button("Simulate ▶").clicked() {
            t.navigate.write(Navigate::Goto(Step::Simulate));
        }
    }
    compare_tool(ui, t, state);
}

/// "Compare robots" under the planner, when the app runs comparisons.
fn compare_tool(ui: &mut egui::Ui, t: &mut Tools, state: &mut UiState) {
    let Some(cmp) = &t.comparison else {
        return;
    };
    let robots: Vec<String> = t.library.as_ref().map_or_else(Vec::new, |lib| {
        lib.robots
            .iter()
            .map(|r| r.name.clone())
            .filter(|n| rpar_core::robot::is_builtin(n))
            .collect()
    });
    let view = crate::compare::CompareView {
        robots: &robots,
        ticked: &cmp.ticked,
        progress: cmp.progress.as_ref(),
        table: cmp.table.as_ref(),
        viewing: cmp.viewing.as_deref(),
        message: cmp.message.as_ref(),
        placement: cmp.placement.as_ref(),
    };
    let mut sent = Vec::new();
    egui::CollapsingHeader::new("Compare robots")
        .default_open(true)
        .show(ui, |ui| {
            sent = crate::compare::compare_panel(ui, &view, &mut state.place);
        });
    for c in sent {
        t.compare.write(c);
    }
}

/// Play, pause, step, scrub, speed; export.
pub(crate) fn playback_panel(
    ui: &mut egui::Ui,
    t: &mut Tools,
    state: &mut UiState,
    source: Option<Entity>,
) {
    let Some(source) = source else {
        ui.label("nothing to play yet");
        return;
    };
    let Ok(tr) = t.paths.get(source) else {
        ui.label("nothing to play yet");
        return;
    };
    let loaded = t.playback.source == Some(source);
    if !loaded {
        if ui.button("Play ▶").clicked() {
            t.play.write(PlaybackCommand::Play(source));
        }
        return;
    }
    let duration = tr.duration();
    ui.horizontal(|ui| {
        if ui.button("⏮").on_hover_text("to the start").clicked() {
            t.play.write(PlaybackCommand::Seek(0.0));
        }
        if ui.button("◀").on_hover_text("one sample back").clicked() {
            t.play.write(PlaybackCommand::Step(-1));
        }
        if t.playback.playing {
            if ui.button("⏸").clicked() {
                t.play.write(PlaybackCommand::Pause);
            }
        } else if ui.button("▶").clicked() {
            t.play.write(PlaybackCommand::Resume);
        }
        if ui.button("▶|").on_hover_text("one sample on").clicked() {
            t.play.write(PlaybackCommand::Step(1));
        }
        let mut looping = t.playback.looping;
        if ui.checkbox(&mut looping, "loop").changed() {
            t.play.write(PlaybackCommand::Loop(looping));
        }
    });
    let mut time = t.playback.time;
    if ui
        .add(
            egui::Slider::new(&mut time, 0.0..=duration.max(1e-6))
                .text("t")
                .suffix(" s")
                .fixed_decimals(2),
        )
        .changed()
    {
        t.play.write(PlaybackCommand::Seek(time));
    }
    let mut speed = t.playback.speed;
    if ui
        .add(
            egui::Slider::new(&mut speed, 0.1..=4.0)
                .logarithmic(true)
                .text("speed")
                .suffix("×"),
        )
        .changed()
    {
        t.play.write(PlaybackCommand::Speed(speed));
    }
    let i = tr.index_at(t.playback.time);
    ui.monospace(format!(
        "{} · sample {}/{} · {:.2}/{:.2} s\neffort so far {:.2} J of {:.2} J",
        tr.name,
        i + 1,
        tr.t.len(),
        t.playback.time,
        duration,
        tr.effort[i],
        tr.effort.last().copied().unwrap_or(0.0)
    ));
    ui.separator();
    ui.strong("Export");
    ui.horizontal(|ui| {
        ui.add(egui::TextEdit::singleline(&mut state.export_dir).desired_width(150.0));
        if ui
            .button("Write programs")
            .on_hover_text("CSV, JSON, ABB RAPID and KUKA KRL into this folder")
            .clicked()
        {
            t.session
                .write(SessionCommand::Export(state.export_dir.clone().into()));
        }
    });
}
