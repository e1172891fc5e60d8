//! The "Register the robot" tool of the familiarise step, drawn from plain state (so that a test
//! can draw it and click it): record pairs of the real robot's joints and the flange marker's
//! observed pose, see each pair's residual, drop one, solve, accept the mount.

use bevy_egui::egui;
use rpar_core::pose::Pose;
use rpar_core::register::{RegisterError, Registration};
use rpar_core::robot::Joints;
use rpar_core::tracking::MarkerStatus;
use rpar_robot::{RecordedPair, RegisterCommand};
use rpar_schedule::Notice;

use crate::{GREEN, RED};

/// What the registration tool shows.
#[derive(Debug, Clone, Copy)]
pub struct RegistrationView<'a> {
    /// The robot's joint count.
    pub dof: usize,
    /// The virtual robot's joints (rad), offered as the real robot's.
    pub current_q: Joints,
    /// The flange marker (role `wrist`): its id, its pose in B and its status; `None` when the
    /// marker map has none.
    pub wrist: Option<(u32, Option<Pose>, MarkerStatus)>,
    /// The pairs recorded.
    pub pairs: &'a [RecordedPair],
    /// The last solve.
    pub result: Option<&'a Result<Registration, RegisterError>>,
    /// What the last command did.
    pub message: Option<&'a Notice>,
}

/// Joints typed as degrees, comma separated: `n` finite numbers, or why not.
pub fn parse_joints_deg(text: &str, n: usize) -> Result<Joints, String> {
    let values: Result<Vec<f64>, _> = text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::parse::<f64>)
        .collect();
    let values = values.map_err(|e| format!("\"{text}\": {e}"))?;
    if values.len() != n || values.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "expected {n} angles in degrees, comma separated; found {}",
            values.len()
        ));
    }
    Ok(Joints::from_fn(n, |i| values[i].to_radians()))
}

fn joints_text(q: &Joints) -> String {
    q.iter()
        .map(|v| format!("{:.2}", v.to_degrees()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Draws the tool; returns the commands its buttons ask for. `joints` is the joints field's
/// text (degrees), `csv` the pairs file's path.
pub fn registration_panel(
    ui: &mut egui::Ui,
    view: &RegistrationView,
    joints: &mut String,
    csv: &mut String,
) -> Vec<RegisterCommand> {
    let mut out = Vec::new();
    ui.label(
        "Fix a marker of role wrist to the real robot's flange. Drive the real robot to 8–20 \
         poses that turn the wrist about different axes; at each, give its joints (from the \
         pendant) and record the pair with the marker's pose.",
    );
    let observed = match view.wrist {
        None => {
            ui.colored_label(RED, "the marker map has no wrist marker");
            None
        }
        Some((id, pose, status)) => {
            let fresh = matches!(status, MarkerStatus::Seen);
            match (pose, fresh) {
                (Some(p), true) => {
                    ui.colored_label(GREEN, format!("flange marker {id}: seen"));
                    Some(p)
                }
                _ => {
                    ui.colored_label(RED, format!("flange marker {id}: not seen now"));
                    None
                }
            }
        }
    };
    ui.horizontal(|ui| {
        ui.label("joints (°)");
        ui.add(egui::TextEdit::singleline(joints).desired_width(190.0));
    });
    if ui
        .small_button("take the robot's joints")
        .on_hover_text("the joints of the virtual robot, set with the sliders")
        .clicked()
    {
        *joints = joints_text(&view.current_q);
    }
    let parsed = parse_joints_deg(joints, view.dof);
    if let Err(e) = &parsed
        && !joints.trim().is_empty()
    {
        ui.colored_label(RED, e);
    }
    let can_record = parsed.is_ok() && observed.is_some();
    if ui
        .add_enabled(can_record, egui::Button::new("Record pair"))
        .clicked()
        && let (Ok(q), Some(observed)) = (parsed, observed)
    {
        out.push(RegisterCommand::Record { q, observed });
    }
    pairs_file(ui, view, csv, &mut out);
    let solved = view.result.and_then(|r| r.as_ref().ok());
    pairs_table(ui, view, solved, &mut out);
    solve_buttons(ui, view, solved, &mut out);
    if let Some(s) = solved {
        solved_lines(ui, s);
    }
    crate::outcome_line(ui, view.message);
    out
}

/// The pairs as a CSV (`q1..qn` in rad, then the marker's `x,y,z,qw,qx,qy,qz` in B): loaded in
/// place of those recorded, or saved.
fn pairs_file(
    ui: &mut egui::Ui,
    view: &RegistrationView,
    csv: &mut String,
    out: &mut Vec<RegisterCommand>,
) {
    ui.horizontal(|ui| {
        ui.add(egui::TextEdit::singleline(csv).desired_width(150.0));
        let named = !csv.trim().is_empty();
        if ui
            .add_enabled(named, egui::Button::new("Load CSV"))
            .on_hover_text("q1..qn (rad), x, y, z, qw, qx, qy, qz: replaces the pairs recorded")
            .clicked()
        {
            out.push(RegisterCommand::Load(csv.trim().into()));
        }
        if ui
            .add_enabled(
                named && !view.pairs.is_empty(),
                egui::Button::new("Save CSV"),
            )
            .clicked()
        {
            out.push(RegisterCommand::Save(csv.trim().into()));
        }
    });
}

/// Each pair with its residual after a solve (outliers in red) and its drop button.
fn pairs_table(
    ui: &mut egui::Ui,
    view: &RegistrationView,
    solved: Option<&Registration>,
    out: &mut Vec<RegisterCommand>,
) {
    if view.pairs.is_empty() {
        return;
    }
    egui::Grid::new("register_pairs")
        .striped(true)
        .show(ui, |ui| {
            ui.label("pair");
            ui.label("mm");
            ui.label("°");
            ui.label("");
            ui.end_row();
            for i in 0..view.pairs.len() {
                ui.label(format!("{}", i + 1));
                match solved.and_then(|s| s.per_pair.get(i).map(|r| (r, s.outliers.contains(&i)))) {
                    Some((r, outlier)) => {
                        let color = if outlier {
                            RED
                        } else {
                            ui.visuals().text_color()
                        };
                        ui.colored_label(color, format!("{:.2}", r.mm));
                        ui.colored_label(color, format!("{:.3}", r.deg));
                    }
                    None => {
                        ui.label("—");
                        ui.label("—");
                    }
                }
                if ui.small_button(format!("drop {}", i + 1)).clicked() {
                    out.push(RegisterCommand::Drop(i));
                }
                ui.end_row();
            }
        });
}

/// Solve (three pairs at least), Accept (a solve), Clear.
fn solve_buttons(
    ui: &mut egui::Ui,
    view: &RegistrationView,
    solved: Option<&Registration>,
    out: &mut Vec<RegisterCommand>,
) {
    ui.horizontal(|ui| {
        if ui
            .add_enabled(view.pairs.len() >= 3, egui::Button::new("Solve"))
            .on_disabled_hover_text("record at least 3 pairs")
            .clicked()
        {
            out.push(RegisterCommand::Solve);
        }
        if ui
            .add_enabled(solved.is_some(), egui::Button::new("Accept mount"))
            .clicked()
        {
            out.push(RegisterCommand::Accept);
        }
        if ui
            .add_enabled(!view.pairs.is_empty(), egui::Button::new("Clear"))
            .clicked()
        {
            out.push(RegisterCommand::Clear);
        }
    });
}

/// The solved mount and the outliers left out.
fn solved_lines(ui: &mut egui::Ui, s: &Registration) {
    let t = s.mount.translation.vector * 1e3;
    let (r, p, y) = s.mount.rotation.euler_angles();
    ui.monospace(format!("mount {:7.1} {:7.1} {:7.1} mm", t.x, t.y, t.z));
    ui.monospace(format!(
        "      {:7.2} {:7.2} {:7.2} °",
        r.to_degrees(),
        p.to_degrees(),
        y.to_degrees()
    ));
    if !s.outliers.is_empty() {
        let list: Vec<String> = s.outliers.iter().map(|i| (i + 1).to_string()).collect();
        ui.colored_label(RED, format!("outliers, left out: pair {}", list.join(", ")));
    }
}
