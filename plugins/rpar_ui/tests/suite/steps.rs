//! The workflow list: Next is disabled with its reason until the next step's input exists, and
//! then sends Next; Back always works; an earlier step can be chosen, a later one only once its
//! input exists; switching methodology is asked of the workflow plugin.

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use rpar_schedule::{Methodology, Navigate, Step, WorkflowFacts};
use rpar_ui::steps::{StepsView, steps_panel};

struct Panel {
    methodology: Methodology,
    current: Step,
    facts: WorkflowFacts,
    sent: Vec<Navigate>,
}

fn harness(current: Step, facts: WorkflowFacts) -> Harness<'static, Panel> {
    Harness::new_ui_state(
        |ui, s: &mut Panel| {
            let view = StepsView {
                methodology: s.methodology,
                current: s.current,
                facts: &s.facts,
                message: None,
            };
            let out = steps_panel(ui, &view);
            s.sent.extend(out);
        },
        Panel {
            methodology: Methodology::ClassI,
            current,
            facts,
            sent: Vec::new(),
        },
    )
}

fn disabled(h: &Harness<'_, Panel>, label: &str) -> bool {
    h.get_by_label(label).accesskit_node().is_disabled()
}

#[test]
fn next_waits_for_the_next_steps_input_and_back_always_works() {
    // In the paint step with no CFV: selecting configurations needs one.
    let mut h = harness(Step::PaintCfv, WorkflowFacts::default());
    h.run();
    assert!(disabled(&h, "Next ▶"));
    h.get_by_label_contains("next: paint the CFV first");
    h.get_by_label("Next ▶").click();
    h.run();
    assert!(h.state().sent.is_empty(), "{:?}", h.state().sent);
    h.get_by_label("◀ Back").click();
    h.run();
    assert_eq!(h.state().sent, vec![Navigate::Back]);
    // A later step whose input is missing cannot be chosen either; an earlier one can.
    assert!(disabled(&h, "• 4. Plan"));
    h.get_by_label("✔ 1. Familiarise").click();
    h.run();
    assert_eq!(
        h.state().sent,
        vec![Navigate::Back, Navigate::Goto(Step::Familiarise)]
    );
    // Painted: Next goes on.
    h.state_mut().facts.spheres = 40;
    h.state_mut().sent.clear();
    h.run();
    assert!(!disabled(&h, "Next ▶"));
    h.get_by_label("Next ▶").click();
    h.run();
    assert_eq!(h.state().sent, vec![Navigate::Next]);
}

#[test]
fn plan_and_simulate_open_only_with_their_inputs() {
    let facts = WorkflowFacts {
        spheres: 40,
        configurations: 1,
        ..Default::default()
    };
    let mut h = harness(Step::SelectConfigurations, facts);
    h.run();
    assert!(disabled(&h, "Next ▶"));
    h.get_by_label_contains("next: select a start and a goal configuration (1 selected)");
    assert!(disabled(&h, "• 5. Simulate"));
    h.state_mut().facts.configurations = 2;
    h.state_mut().facts.has_goal = true;
    h.run();
    assert!(!disabled(&h, "Next ▶"));
    assert!(disabled(&h, "• 5. Simulate"), "nothing planned yet");
    h.state_mut().facts.planned = true;
    h.run();
    h.get_by_label("✔ 5. Simulate").click();
    h.run();
    assert_eq!(h.state().sent, vec![Navigate::Goto(Step::Simulate)]);
}
