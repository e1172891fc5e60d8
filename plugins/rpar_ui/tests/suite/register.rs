//! The "Register the robot" tool: Record is refused until the flange marker is seen and the
//! joints parse, and then records exactly what was typed with the marker's pose; Solve needs three
//! pairs, Accept a solve; each pair can be dropped; outliers are named.

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use rpar_core::Pose;
use rpar_core::pose::from_xyz_rpy;
use rpar_core::register::{RegisterSettings, Registration, register_pairs, synthetic_pairs};
use rpar_core::robot::Joints;
use rpar_core::tracking::MarkerStatus;
use rpar_robot::{RecordedPair, RegisterCommand};
use rpar_ui::register::{RegistrationView, registration_panel};

struct Panel {
    current_q: Joints,
    wrist: Option<(u32, Option<Pose>, MarkerStatus)>,
    pairs: Vec<RecordedPair>,
    result: Option<Result<Registration, rpar_core::register::RegisterError>>,
    text: String,
    csv: String,
    sent: Vec<RegisterCommand>,
}

fn marker_pose() -> Pose {
    from_xyz_rpy([0.4, 0.1, 0.3], [0.1, 0.2, 0.3])
}

fn panel(pairs: usize, seen: bool) -> Panel {
    Panel {
        current_q: Joints::from_fn(6, |i| 0.1 * (i as f64 + 1.0)),
        wrist: Some((
            3,
            Some(marker_pose()),
            if seen {
                MarkerStatus::Seen
            } else {
                MarkerStatus::Lost { age: 1.0 }
            },
        )),
        pairs: (0..pairs)
            .map(|i| RecordedPair {
                q: Joints::from_fn(6, |j| 0.05 * (i + j) as f64),
                observed: marker_pose(),
            })
            .collect(),
        result: None,
        text: String::new(),
        csv: String::new(),
        sent: Vec::new(),
    }
}

fn harness(state: Panel) -> Harness<'static, Panel> {
    Harness::new_ui_state(
        |ui, s: &mut Panel| {
            let view = RegistrationView {
                dof: 6,
                current_q: s.current_q,
                wrist: s.wrist,
                pairs: &s.pairs,
                result: s.result.as_ref(),
                message: None,
            };
            let (mut text, mut csv) = (std::mem::take(&mut s.text), std::mem::take(&mut s.csv));
            let out = registration_panel(ui, &view, &mut text, &mut csv);
            (s.text, s.csv) = (text, csv);
            s.sent.extend(out);
        },
        state,
    )
}

fn disabled(h: &Harness<'_, Panel>, label: &str) -> bool {
    h.get_by_label(label).accesskit_node().is_disabled()
}

#[test]
fn record_waits_for_the_marker_and_the_joints_then_records_what_was_typed() {
    // The marker lost: nothing can be recorded, whatever is typed.
    let mut h = harness(panel(0, false));
    h.run();
    assert!(disabled(&h, "Record pair"));
    h.get_by_label_contains("not seen now");
    h.get_by_label("take the robot's joints").click();
    h.run();
    h.get_by_label("Record pair").click();
    h.run();
    assert!(h.state().sent.is_empty(), "{:?}", h.state().sent);
    // Seen, but the joints do not parse.
    let mut h = harness(panel(0, true));
    h.state_mut().text = "10, 20, 30".into();
    h.run();
    assert!(disabled(&h, "Record pair"));
    h.get_by_label_contains("expected 6 angles");
    // Seen, and typed: the pair is the joints in radians with the marker's pose.
    h.state_mut().text = "10, -20, 30, 0, 45, 90".into();
    h.run();
    assert!(!disabled(&h, "Record pair"));
    h.get_by_label("Record pair").click();
    h.run();
    let want: Vec<f64> = [10.0f64, -20.0, 30.0, 0.0, 45.0, 90.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    match h.state().sent.as_slice() {
        [RegisterCommand::Record { q, observed }] => {
            assert!(
                q.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-12),
                "{q:?}"
            );
            assert_eq!(*observed, marker_pose());
        }
        other => panic!("expected one Record, got {other:?}"),
    }
    // "take the robot's joints" fills in the virtual robot's joints.
    h.get_by_label("take the robot's joints").click();
    h.run();
    let current = h.state().current_q;
    let typed: Vec<f64> = h
        .state()
        .text
        .split(',')
        .map(|v| v.trim().parse::<f64>().expect("a number"))
        .collect();
    assert!(
        typed
            .iter()
            .zip(current.iter())
            .all(|(t, q)| (t - q.to_degrees()).abs() < 0.01)
    );
}

#[test]
fn solve_needs_three_pairs_accept_needs_a_solve_and_a_pair_can_be_dropped() {
    let mut h = harness(panel(2, true));
    h.run();
    assert!(disabled(&h, "Solve"), "two pairs cannot be solved");
    assert!(disabled(&h, "Accept mount"));
    let mut h = harness(panel(3, true));
    h.run();
    assert!(!disabled(&h, "Solve"));
    assert!(disabled(&h, "Accept mount"), "nothing solved yet");
    h.get_by_label("Solve").click();
    h.run();
    h.get_by_label("drop 2").click();
    h.run();
    assert_eq!(
        h.state().sent,
        vec![RegisterCommand::Solve, RegisterCommand::Drop(1)]
    );
    // A solve with an outlier: Accept is offered, the outlier named, each residual shown.
    let mount = from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 0.05]);
    let mut pairs = synthetic_pairs(
        &mount,
        &from_xyz_rpy([0.0, 0.0, 0.06], [0.0, 0.0, 0.3]),
        8,
        0.3,
        0.05,
        4,
    );
    pairs[1].observed = from_xyz_rpy([0.03, 0.0, 0.0], [0.0, 0.0, 0.0]) * pairs[1].observed;
    let solved = register_pairs(&pairs, &RegisterSettings::default()).expect("solves");
    assert_eq!(solved.outliers, vec![1]);
    let mut state = panel(8, true);
    state.result = Some(Ok(solved));
    let mut h = harness(state);
    h.run();
    assert!(!disabled(&h, "Accept mount"));
    h.get_by_label("outliers, left out: pair 2");
    h.get_by_label_contains("mount ");
    h.get_by_label("Accept mount").click();
    h.run();
    h.get_by_label("Clear").click();
    h.run();
    assert_eq!(
        h.state().sent,
        vec![RegisterCommand::Accept, RegisterCommand::Clear]
    );
}

#[test]
fn pairs_load_from_and_save_to_the_named_csv() {
    // No file named: neither button works; no pair: nothing to save.
    let mut h = harness(panel(0, true));
    h.run();
    assert!(disabled(&h, "Load CSV") && disabled(&h, "Save CSV"));
    h.state_mut().csv = " pairs/cell.csv ".into();
    h.run();
    assert!(!disabled(&h, "Load CSV"));
    assert!(disabled(&h, "Save CSV"), "no pair to save");
    h.get_by_label("Load CSV").click();
    h.run();
    let mut h2 = harness(panel(4, true));
    h2.state_mut().csv = "saved.csv".into();
    h2.run();
    h2.get_by_label("Save CSV").click();
    h2.run();
    assert_eq!(
        h.state().sent,
        vec![RegisterCommand::Load("pairs/cell.csv".into())]
    );
    assert_eq!(
        h2.state().sent,
        vec![RegisterCommand::Save("saved.csv".into())]
    );
}
