//! The planner's controls: Plan is refused with the reason while there is no CFV or no goal,
//! and then asks for a plan; while a job runs the settings are locked, Cancel stops it and its
//! progress shows; a failed leg is named; a changed setting is sent as the whole settings; the
//! CFV's guide is left to rpar, turned off or weighted; the leg table lists each leg's searches.

use bevy_egui::egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use rpar_core::plan::{PlannerChoice, TaskSettings};
use rpar_schedule::JobProgress;
use rpar_ui::planner::{PlannerAction, PlannerView, planner_controls};

struct Panel {
    settings: TaskSettings,
    running: bool,
    ready: Result<(), String>,
    progress: Option<JobProgress>,
    failed: Option<(usize, String)>,
    sent: Vec<PlannerAction>,
}

fn harness(ready: Result<(), String>) -> Harness<'static, Panel> {
    Harness::new_ui_state(
        |ui, s: &mut Panel| {
            let view = PlannerView {
                settings: &s.settings,
                running: s.running,
                ready: s.ready.clone(),
                progress: s.progress.as_ref(),
                failed: s.failed.clone(),
                selection_error: None,
            };
            let out = planner_controls(ui, &view);
            s.sent.extend(out);
        },
        Panel {
            settings: TaskSettings::default(),
            running: false,
            ready,
            progress: None,
            failed: None,
            sent: Vec::new(),
        },
    )
}

#[test]
fn plan_is_refused_without_a_cfv_and_asked_for_with_one() {
    let mut h = harness(Err(
        "paint the CFV first: the planner searches inside it".into()
    ));
    h.run();
    assert!(h.get_by_label("Plan").accesskit_node().is_disabled());
    h.get_by_label_contains("paint the CFV first");
    h.get_by_label("Plan").click();
    h.run();
    assert!(h.state().sent.is_empty(), "{:?}", h.state().sent);
    h.state_mut().ready = Ok(());
    h.run();
    h.get_by_label("Plan").click();
    h.run();
    assert_eq!(h.state().sent, vec![PlannerAction::Plan]);
}

#[test]
fn a_running_plan_can_be_cancelled_and_a_failed_leg_is_named() {
    let mut h = harness(Ok(()));
    h.state_mut().running = true;
    h.state_mut().progress = Some(JobProgress {
        iteration: 120,
        best: 0.1,
        phase: "leg 1 of 2".into(),
        elapsed: 0.4,
        values: vec![],
    });
    h.run_steps(4);
    assert!(h.get_by_label("Plan").accesskit_node().is_disabled());
    h.get_by_label_contains("leg 1 of 2 · iteration 120 · best dist-to-goal 5.73°");
    h.get_by_label("Cancel").click();
    h.run_steps(4);
    assert_eq!(h.state().sent, vec![PlannerAction::Cancel]);
    h.state_mut().running = false;
    h.state_mut().failed = Some((1, "beam exhausted".into()));
    h.run();
    h.get_by_label("leg 2: beam exhausted");
}

/// The guide's combo box: the fourth (planner, neighbourhood, coarse factor, guide).
fn open_guide(h: &mut Harness<'static, Panel>) {
    h.get_all_by_role(Role::ComboBox)
        .nth(3)
        .expect("four combo boxes: planner, neighbourhood, coarse factor, guide")
        .click();
    h.run_steps(3);
}

/// The guide in the settings sent: the beam's.
fn sent_guide(h: &Harness<'static, Panel>) -> Option<Option<f64>> {
    match h.state().sent.last()? {
        PlannerAction::Settings(TaskSettings {
            planner: PlannerChoice::Beam { guide, .. },
            ..
        }) => Some(*guide),
        _ => None,
    }
}

#[test]
fn the_guide_is_left_to_rpar_turned_off_or_weighted() {
    let mut h = harness(Ok(()));
    h.run();
    h.get_by_label("guided by the CFV");
    open_guide(&mut h);
    h.get_by_label("off").click();
    h.run_steps(3);
    assert_eq!(sent_guide(&h), Some(Some(0.0)), "{:?}", h.state().sent);
    // The panel shows what it was given: take the settings sent, as the app does.
    let apply = |h: &mut Harness<'static, Panel>| {
        if let Some(PlannerAction::Settings(s)) = h.state().sent.last().cloned() {
            h.state_mut().settings = s;
        }
        h.run_steps(3);
    };
    apply(&mut h);
    open_guide(&mut h);
    h.get_by_label("weight").click();
    h.run_steps(3);
    assert_eq!(
        sent_guide(&h),
        Some(Some(rpar_core::plan::GUIDE_WEIGHT)),
        "{:?}",
        h.state().sent
    );
    apply(&mut h);
    assert!(
        h.query_all_by_value("32 rad a reach").count() > 0,
        "the combo box and the weight show 32 rad a reach"
    );
    open_guide(&mut h);
    h.get_by_label("auto").click();
    h.run_steps(3);
    assert_eq!(sent_guide(&h), Some(None), "{:?}", h.state().sent);
}

/// The leg table of a planned task says of how many searches the leg's path is the best, and on
/// hover lists each of them as the plan reports it (factor, ranking, the path's effort, cycle
/// time and waypoints, or that it found none), the kept one marked.
#[test]
fn the_leg_table_lists_the_searches_compared_on_hover() {
    use rpar_core::job::JobControl;
    use rpar_core::plan::plan_task;
    use rpar_core::validity::{CheckSettings, Validator};
    let (robot, a, b, cfv) = rpar_core::scenario::reference_task().expect("the reference task");
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let plan = plan_task(
        &robot,
        &v,
        &[a, b],
        &TaskSettings::default(),
        &JobControl::none(),
    )
    .expect("a path");
    let tried = plan.legs[0].stats.tried.clone();
    assert!(tried.len() >= 2, "{tried:?}");
    let mut h = Harness::new_ui_state(
        |ui, plan: &mut rpar_core::plan::TaskPlan| rpar_ui::planner::leg_table(ui, plan),
        plan,
    );
    h.run();
    let label = format!("(best of {})", tried.len());
    h.get_by_label_contains(&label).hover();
    h.run();
    for t in &tried {
        let ranked = if t.guided { "guided" } else { "unguided" };
        let line = match t.path {
            Some(p) => format!(
                "{}ε {ranked}: {:.2} J, {:.3} s, {} waypoints{}",
                t.coarse,
                p.effort,
                p.duration_s,
                p.waypoints,
                if t.kept { " (kept)" } else { "" }
            ),
            None => format!(
                "{}ε {ranked}: no path in {} iterations",
                t.coarse, t.iterations
            ),
        };
        h.get_by_label_contains(&line);
    }
}
