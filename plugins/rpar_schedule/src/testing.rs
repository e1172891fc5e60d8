//! Headless apps for the plugin crates' tests and the app's: `MinimalPlugins` with states and
//! transforms, the frame phases chained, and an update loop that waits for the task pool.

use std::time::Duration;

use bevy::prelude::*;
use bevy::state::app::StatesPlugin;

/// An app with no renderer, states and transforms, and the [`crate::AppSystems`] phases
/// chained; add the plugins under test.
pub fn headless() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, StatesPlugin, TransformPlugin));
    crate::configure(&mut app);
    app
}

/// Updates `app` until `done` holds, 1 ms apart so jobs on the task pool get time, at most
/// `updates` times; whether it held.
pub fn run_until(app: &mut App, updates: usize, done: impl Fn(&App) -> bool) -> bool {
    for _ in 0..updates {
        app.update();
        if done(app) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}
