//! The headless test harness: `MinimalPlugins` plus the plugins under test, manual time, and a
//! fake camera that injects marker detections the way the camera worker sends them.
#![allow(dead_code)]

use std::time::Duration;

use bevy::prelude::*;
use bevy::state::app::StatesPlugin;
use bevy::time::TimeUpdateStrategy;
use rpar_camera::{MarkerObservations, Observation};
use rpar_core::pose::{self, Pose};
use rpar_core::tracking::{MarkerMap, TrackSettings};
use rpar_markers::TrackingConfig;
use rpar_robot::{ProbeTool, RobotChoice, RobotLibrary};

/// Frame period of the fake camera (s).
pub const DT: f64 = 1.0 / 30.0;

/// The bench marker map of the default scene.
pub fn bench_map() -> MarkerMap {
    MarkerMap::load(std::path::Path::new("assets/markers/bench.ron")).expect("bench map")
}

/// An app with the markers and robot plugins and the `robot` at the base, stepping `DT` per
/// update, started.
pub fn app(robot: &str) -> App {
    let mut app = unstarted(robot);
    start(&mut app);
    app
}

/// Finishes building an app and runs its first update.
pub fn start(app: &mut App) {
    app.finish();
    app.cleanup();
    app.update();
}

/// An app on the scene at `path` through the session plugin, as the window opens it, with
/// `more` added before it starts.
pub fn scene_app_with(path: &str, more: impl FnOnce(&mut App)) -> (App, rpar_scene::Scene) {
    let scene = rpar_scene::Scene::load(std::path::Path::new(path)).expect("scene");
    let mut app = unstarted(&scene.robot.name);
    app.add_plugins((
        rpar_schedule::WorkflowPlugin,
        rpar_cfv::CfvPlugin,
        rpar_planner::PlannerPlugin,
        rpar_curves::CurvesPlugin,
        rpar::session::SessionPlugin,
    ));
    app.insert_resource(scene.clone());
    more(&mut app);
    start(&mut app);
    app.update();
    (app, scene)
}

/// [`app`] before it is started, for adding more plugins.
pub fn unstarted(robot: &str) -> App {
    let map = bench_map();
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, StatesPlugin, TransformPlugin));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        DT,
    )));
    rpar::app::configure(&mut app);
    let library = RobotLibrary::builtins().expect("built-ins");
    let tip = map
        .by_role(rpar_core::tracking::MarkerRole::Probe)
        .and_then(|m| m.tip)
        .expect("probe tip");
    app.insert_resource(TrackingConfig {
        map,
        settings: TrackSettings::default(),
    })
    .insert_resource(library)
    .insert_resource(RobotChoice {
        name: robot.into(),
        mount: None,
        start: None,
    })
    .insert_resource(ProbeTool::at_tip(&nalgebra::Vector3::from(tip)));
    app.add_plugins((rpar_markers::MarkersPlugin, rpar_robot::RobotPlugin));
    app
}

/// A camera at a fixed place that reports markers at given base-frame poses.
pub struct FakeCamera {
    /// `camera_T_base`.
    pub camera_t_base: Pose,
    /// Time of the next frame.
    pub t: f64,
    frame: u64,
}

impl Default for FakeCamera {
    fn default() -> Self {
        let base_t_cam = rpar_camera::default_camera_pose();
        Self {
            camera_t_base: base_t_cam.inverse(),
            t: 0.0,
            frame: 0,
        }
    }
}

impl FakeCamera {
    /// One frame seeing `markers` (id, `base_T_marker`), then one app update.
    pub fn frame(&mut self, app: &mut App, markers: &[(u32, Pose)]) {
        let observations = markers
            .iter()
            .map(|(id, base_t)| Observation {
                id: *id,
                corners: [[0.0; 2]; 4],
                camera_t_marker: self.camera_t_base * base_t,
                reproj_px: 0.1,
                members: None,
                used: Vec::new(),
            })
            .collect();
        app.world_mut().write_message(MarkerObservations {
            time: self.t,
            frame: self.frame,
            observations,
        });
        self.t += DT;
        self.frame += 1;
        app.update();
    }

    /// `n` frames seeing the same markers.
    pub fn frames(&mut self, app: &mut App, n: usize, markers: &[(u32, Pose)]) {
        for _ in 0..n {
            self.frame(app, markers);
        }
    }
}

/// Updates `app` until `done` holds (at most 4000 updates, 2 ms apart, so jobs on the task pool
/// get time); whether it did.
pub fn run_until<F: Fn(&mut App) -> bool>(app: &mut App, done: F) -> bool {
    for _ in 0..4000 {
        app.update();
        if done(app) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    false
}

/// `base_T_marker` from position and roll-pitch-yaw in degrees.
pub fn at(xyz: [f64; 3], rpy_deg: [f64; 3]) -> Pose {
    pose::from_xyz_rpy(xyz, rpy_deg.map(f64::to_radians))
}

/// The single component of type `C` on an entity with `With`.
pub fn single<C: Component + Clone, W: Component>(app: &mut App) -> C {
    let world = app.world_mut();
    let mut q = world.query_filtered::<&C, With<W>>();
    q.single(world).expect("exactly one").clone()
}
