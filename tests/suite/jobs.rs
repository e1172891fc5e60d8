//! Long jobs as entities under headless schedules: a `PlanRequest` runs on the async compute
//! pool to a `PlannedPath` whose every segment the CFV check accepts, progress is reported, and
//! cancelling stops the job and leaves no job behind. The CFV's spheres become entities.

use crate::harness;

use bevy::prelude::*;
use rpar_cfv::{CfvSphere, CfvVolume};
use rpar_core::plan::{PlanError, PlannerChoice, Search, TaskSettings};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_planner::{CancelJob, JobProgress, PlanFailed, PlanJob, PlanRequest, PlannedPath};

fn app_with_reference_task() -> (App, rpar_core::Joints, rpar_core::Joints) {
    let (_, a, b, cfv) = rpar_core::scenario::reference_task().expect("task");
    let mut app = harness::unstarted("puma560");
    app.add_plugins((rpar_cfv::CfvPlugin, rpar_planner::PlannerPlugin));
    app.insert_resource(CfvVolume(cfv));
    harness::start(&mut app);
    app.update();
    (app, a, b)
}

#[test]
fn a_plan_request_runs_to_a_valid_planned_path() {
    let (mut app, a, b) = app_with_reference_task();
    let n = {
        let w = app.world_mut();
        w.query::<&CfvSphere>().iter(w).count()
    };
    assert_eq!(n, 40, "one entity per sphere");
    let e = app
        .world_mut()
        .spawn(PlanRequest {
            name: "ref".into(),
            configurations: vec![a, b],
            settings: TaskSettings::default(),
        })
        .id();
    app.update();
    assert!(
        app.world().get::<PlanJob>(e).is_some(),
        "the request became a job"
    );
    assert!(app.world().get::<JobProgress>(e).is_some());
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<PlannedPath>(e)
        .is_some()));
    assert!(
        app.world().get::<PlanJob>(e).is_none(),
        "no job left behind"
    );
    let path = app.world().get::<PlannedPath>(e).expect("path").clone();
    let cfv = app.world().resource::<CfvVolume>().0.clone();
    let v = Validator::new(&path.robot, &cfv, &[], CheckSettings::default());
    let w = &path.plan.waypoints;
    assert!((w[0] - a).norm() < 1e-12 && (w[w.len() - 1] - b).norm() < 1e-12);
    for s in w.windows(2) {
        assert!(v.check_segment(&s[0], &s[1]).is_ok(), "segment invalid");
    }
    // The timed samples, checked densely, stay inside the volume.
    for q in &path.plan.timed.q {
        assert!(v.check(q).is_ok());
    }
}

#[test]
fn cancelling_stops_the_job_and_leaves_none_behind() {
    let (mut app, a, b) = app_with_reference_task();
    // A step of 0.01°: the search would take minutes.
    let settings = TaskSettings {
        planner: PlannerChoice::Beam {
            k: 8,
            eps_deg: vec![0.01],
            neighbourhood: Default::default(),
            coarse: 1,
            threads: 1,
            backtrack: true,
            search: Search::Default,
            guide: None,
        },
        max_iterations: 10_000_000,
        max_time_s: 600.0,
        ..TaskSettings::default()
    };
    let e = app
        .world_mut()
        .spawn(PlanRequest {
            name: "never".into(),
            configurations: vec![a, b],
            settings,
        })
        .id();
    app.update();
    assert!(app.world().get::<PlanJob>(e).is_some());
    app.world_mut().trigger(CancelJob { entity: e });
    let t0 = std::time::Instant::now();
    assert!(harness::run_until(&mut app, |app| app
        .world()
        .get::<PlanJob>(e)
        .is_none()));
    assert!(t0.elapsed().as_secs_f64() < 30.0);
    let failed = app.world().get::<PlanFailed>(e).expect("failed");
    assert!(
        matches!(failed.error, PlanError::Cancelled { .. }),
        "{:?}",
        failed.error
    );
    assert!(app.world().get::<PlannedPath>(e).is_none());
}
