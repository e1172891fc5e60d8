//! The planner plugin headless: a restored task becomes the selection, a plan of it runs as a
//! job and ends in a path from the start to the goal through configurations the core
//! validator accepts inside the CFV, with a playable trajectory; a loaded path is the current
//! plan.

use bevy::prelude::*;
use rpar_cfv::{Brush, CfvCommand, CfvPlugin};
use rpar_core::plan::TaskSettings;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_planner::{CurrentPlan, PlanCommand, PlannedPath, PlannerPlugin, RestoreTask, Selection};
use rpar_robot::Trajectory;
use rpar_schedule::testing::{headless, run_until};
use rpar_schedule::{WorkflowFacts, WorkflowPlugin};

fn app() -> App {
    let mut app = headless();
    rpar_robot::add_builtin_robot(&mut app, "puma560").expect("built-in");
    app.add_plugins((WorkflowPlugin, CfvPlugin, PlannerPlugin));
    app.update();
    app
}

#[test]
fn a_restored_task_plans_through_the_cfv_into_a_playable_path() {
    let (robot, a, b, tube) = rpar_core::scenario::reference_task().expect("task");
    let mut app = app();
    app.world_mut().write_message(CfvCommand::Restore {
        cfv: Box::new(tube.clone()),
        brush: Brush::default(),
    });
    app.world_mut().write_message(RestoreTask {
        configurations: Some(vec![a, b]),
        settings: Some(TaskSettings::default()),
        path: None,
    });
    app.update();
    let s = app.world().resource::<Selection>().clone();
    assert_eq!(
        (s.start, s.goal, s.intermediates.len()),
        (Some(a), Some(b), 0)
    );
    app.world_mut().write_message(PlanCommand::Start);
    app.update();
    let e = app
        .world()
        .resource::<CurrentPlan>()
        .0
        .expect("a plan entity");
    assert!(
        run_until(&mut app, 20_000, |a| a
            .world()
            .get::<PlannedPath>(e)
            .is_some()),
        "the plan finished"
    );
    app.update();
    let plan = &app.world().get::<PlannedPath>(e).expect("planned").plan;
    assert_eq!(plan.waypoints.first(), Some(&a));
    assert_eq!(plan.waypoints.last(), Some(&b));
    let v = Validator::new(&robot, &tube, &[], CheckSettings::default());
    for q in &plan.timed.q {
        assert_eq!(v.check(q), Ok(()), "every timed sample is inside the CFV");
    }
    let tr = app.world().get::<Trajectory>(e).expect("playable");
    assert_eq!(tr.t, plan.timed.t);
    assert!(app.world().resource::<WorkflowFacts>().planned);

    // A saved path, restored, is the current plan (the old one goes).
    let (t, q) = (plan.timed.t.clone(), plan.timed.q.clone());
    app.world_mut().write_message(RestoreTask {
        configurations: None,
        settings: None,
        path: Some((t.clone(), q.clone())),
    });
    app.update();
    app.update();
    let loaded = app.world().resource::<CurrentPlan>().0.expect("loaded");
    assert_ne!(loaded, e);
    assert!(app.world().get_entity(e).is_err(), "the old plan is gone");
    assert_eq!(app.world().get::<Trajectory>(loaded).expect("path").q, q);
    assert_eq!(app.world().resource::<Selection>().count(), 0);
}
