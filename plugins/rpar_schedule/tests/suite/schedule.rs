//! The schedule crate headless: a kind of job runs on the task pool and writes its outcome
//! back, reports progress, and stops when cancelled; the workflow takes the plugins' facts and
//! gates the steps on them; session outcomes are kept; step keys are the scene format's.

use std::time::Duration;

use bevy::ecs::system::EntityCommands;
use bevy::prelude::*;
use rpar_core::job::{JobControl, Progress};
use rpar_schedule::testing::{headless, run_until};
use rpar_schedule::{
    CancelJob, Fact, JobKind, JobProgress, Methodology, Navigate, Notice, Running, SessionOutcome,
    SessionStatus, Step, Workflow, WorkflowFacts, WorkflowPlugin, cancel_jobs, poll_jobs,
};

/// Sums 1..=n, one term per iteration, checking the cancel flag as it goes.
struct Summing;

/// What a summing job ended with.
#[derive(Component, Debug, PartialEq)]
enum Sum {
    Done(u64),
    Cancelled { at: u64 },
}

impl JobKind for Summing {
    type Outcome = Sum;
    type Context = u64;

    fn write_back(ec: &mut EntityCommands, offset: &u64, outcome: Sum) {
        ec.insert(match outcome {
            Sum::Done(s) => Sum::Done(s + offset),
            c => c,
        });
    }
}

fn sum(n: u64, pause: Duration, control: &JobControl) -> Sum {
    let mut s = 0;
    for i in 1..=n {
        if control.cancelled() {
            return Sum::Cancelled { at: i };
        }
        s += i;
        control.report(&Progress {
            iteration: i as usize,
            best: (n - i) as f64,
            phase: "summing",
            values: vec![],
        });
        std::thread::sleep(pause);
    }
    Sum::Done(s)
}

fn job_app() -> App {
    let mut app = App::new();
    app.add_plugins(MinimalPlugins)
        .add_observer(cancel_jobs::<Summing>)
        .add_systems(Update, poll_jobs::<Summing>);
    app.update();
    app
}

#[test]
fn a_job_writes_its_outcome_back_and_its_progress_as_it_goes() {
    let mut app = job_app();
    let e = app
        .world_mut()
        .spawn(Running::<Summing>::start(1000, |c| {
            sum(200, Duration::from_micros(200), c)
        }))
        .id();
    assert!(run_until(&mut app, 20_000, |a| a
        .world()
        .get::<Sum>(e)
        .is_some()));
    let w = app.world();
    assert_eq!(w.get::<Sum>(e), Some(&Sum::Done(200 * 201 / 2 + 1000)));
    assert!(w.get::<Running<Summing>>(e).is_none(), "the job is gone");
    let p = w.get::<JobProgress>(e).expect("progress");
    assert_eq!(p.phase, "summing");
    assert!(p.iteration <= 200 && p.best == (200 - p.iteration) as f64);
}

#[test]
fn cancelling_stops_the_job_at_its_next_check() {
    let mut app = job_app();
    let e = app
        .world_mut()
        .spawn(Running::<Summing>::start(0, |c| {
            sum(1_000_000, Duration::from_millis(1), c)
        }))
        .id();
    assert!(run_until(&mut app, 20_000, |a| a
        .world()
        .get::<JobProgress>(e)
        .is_some_and(|p| p.iteration > 3)));
    app.world_mut().trigger(CancelJob { entity: e });
    assert!(run_until(&mut app, 20_000, |a| a
        .world()
        .get::<Sum>(e)
        .is_some()));
    match app.world().get::<Sum>(e) {
        Some(Sum::Cancelled { at }) => assert!(*at > 3 && *at < 1_000_000),
        other => panic!("expected a cancelled job, got {other:?}"),
    }
}

fn workflow_app() -> App {
    let mut app = headless();
    app.add_plugins(WorkflowPlugin);
    app.update();
    app
}

fn go(app: &mut App, to: Navigate) -> Step {
    app.world_mut().write_message(to);
    app.update();
    app.update();
    *app.world().resource::<State<Step>>().get()
}

#[test]
fn facts_from_the_plugins_gate_the_steps() {
    let mut app = workflow_app();
    assert_eq!(go(&mut app, Navigate::Next), Step::PaintCfv);
    // No spheres yet: selecting is refused, and says why.
    assert_eq!(go(&mut app, Navigate::Next), Step::PaintCfv);
    let why = app.world().resource::<Workflow>().message.clone();
    assert!(why.is_some_and(|m| m.contains("paint the CFV first")));
    app.world_mut().write_message(Fact::Volume { spheres: 12 });
    assert_eq!(go(&mut app, Navigate::Next), Step::SelectConfigurations);
    assert_eq!(app.world().resource::<WorkflowFacts>().spheres, 12);
    // A running job holds the user where they are; going back is always allowed.
    app.world_mut().write_message(Fact::Plan {
        configurations: 2,
        has_goal: true,
        planned: false,
        planning: true,
    });
    assert_eq!(go(&mut app, Navigate::Next), Step::SelectConfigurations);
    assert_eq!(go(&mut app, Navigate::Back), Step::PaintCfv);
    // One fact leaves the others' parts alone.
    app.world_mut().write_message(Fact::Curve {
        demos: 3,
        learned: true,
        oriented: false,
        followed: false,
        curving: false,
    });
    app.update();
    let f = app.world().resource::<WorkflowFacts>().clone();
    assert_eq!((f.spheres, f.configurations, f.demos), (12, 2, 3));
    assert!(f.planning && f.learned);
    // A saved session resumes where it was, whatever the facts.
    assert_eq!(
        go(
            &mut app,
            Navigate::Resume(Methodology::ClassII, Step::FollowCurve)
        ),
        Step::FollowCurve
    );
    assert_eq!(
        app.world().resource::<Workflow>().methodology,
        Methodology::ClassII
    );
}

#[test]
fn session_outcomes_are_kept_and_step_keys_are_the_scene_formats() {
    let mut app = workflow_app();
    app.world_mut().write_message(SessionOutcome(Notice::Failed(
        "mine.ron: no such folder".into(),
    )));
    app.update();
    assert_eq!(
        app.world().resource::<SessionStatus>().message,
        Some(Notice::Failed("mine.ron: no such folder".into()))
    );
    let keys: Vec<&str> = Step::ALL.iter().map(|s| s.key()).collect();
    assert_eq!(keys, rpar_scene::STEP_KEYS);
    for s in Step::ALL {
        assert_eq!(Step::from_key(s.key()), Some(s));
    }
    assert_eq!(Step::from_key("painting"), None);
}
