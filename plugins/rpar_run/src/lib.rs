//! rpar's runner, Bevy-free: the one way a scene is run, in the process that asks.
//!
//! - [`run`]: a scene's Class I tasks planned and its Class II curves learned and followed, side
//!   by side, then its files written and its [`report::RunReport`] (`rpar run`).
//! - [`compare`]: candidate robots on a scene's own tasks, each run as [`run`] runs a scene and
//!   measured ([`report::CompareRow`]; `rpar compare`, the window's "Compare robots").
//! - [`place`]: the placement search of one robot over a grid of the bench
//!   ([`report::PlacementReport`]; `rpar compare --place`, the window's "Where to bolt it").
//! - [`report`]: the typed reports, which are the JSON files.
//! - [`export`], [`plot`], [`png`]: the files of a path (CSV, robot programs, plots).
//!
//! Everything parallel runs on one `rayon` pool (the global one, or the one a caller installs
//! with [`pool`]): candidates, cells, a scene's tasks and curves, and inside them the beam
//! search's candidate checks and the learner's model candidates, nested by work stealing.
//! Progress is a [`Tally`]; cancellation is the core's `JobControl`.

pub mod compare;
pub mod export;
pub mod place;
pub mod plot;
pub mod png;
pub mod report;
pub mod run;

use std::path::PathBuf;
use std::sync::Mutex;

/// Why a plot or a PNG could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ImageError {
    /// The plot font is missing or unusable.
    #[error("{path}: {message} (install fonts-dejavu-core)")]
    Font {
        /// The font file.
        path: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// Drawing failed.
    #[error("cannot draw the plot: {0}")]
    Draw(String),
    /// Encoding failed.
    #[error("cannot encode the PNG: {0}")]
    Encode(String),
}

/// Why a run, a comparison or a placement search could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scene (or a candidate's scene) cannot be used.
    #[error(transparent)]
    Scene(#[from] rpar_scene::SceneError),
    /// The robot cannot be loaded.
    #[error(transparent)]
    Robot(#[from] rpar_core::RobotError),
    /// A path's files could not be written.
    #[error(transparent)]
    Export(#[from] export::ExportError),
    /// A plot could not be made.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// The CFV could not be written.
    #[error(transparent)]
    CfvFile(#[from] rpar_core::cfv::CfvFileError),
    /// A file or folder could not be written.
    #[error("{}: {source}", path.display())]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A report could not be serialised.
    #[error("cannot format the report: {0}")]
    Json(#[from] serde_json::Error),
    /// A scene could not be serialised.
    #[error("cannot format the scene: {0}")]
    Ron(#[from] ron::Error),
    /// The thread pool could not be started.
    #[error("cannot start {threads} threads: {message}")]
    Pool {
        /// Threads asked for.
        threads: usize,
        /// Why not.
        message: String,
    },
    /// A placement search needs something to place.
    #[error("{0}")]
    BadInput(String),
    /// Cancelled: nothing more was written.
    #[error("cancelled")]
    Cancelled,
}

/// A pool of `threads` threads (0: [`rpar_core::plan::default_threads`]) to run a comparison or a
/// placement search on with `install`; nested parallel work (a candidate's tasks, the beam's
/// checks) runs on the same threads.
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, RunError> {
    let threads = if threads == 0 {
        rpar_core::plan::default_threads()
    } else {
        threads
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RunError::Pool {
            threads,
            message: e.to_string(),
        })
}

/// Sizes the process's global pool, where `rpar run`'s and `rpar plan`'s searches and the
/// window's plan jobs check their candidates, to [`rpar_core::plan::default_threads`] threads
/// (`RPAR_THREADS`, or one per core). Call it once, first; if the pool already runs, it stays.
pub fn size_global_pool() {
    // An error only says the global pool was already built (by an earlier call): it stays.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(rpar_core::plan::default_threads())
        .build_global();
}

/// What a comparison or a placement search counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Unit {
    /// Candidate robots.
    #[default]
    Robots,
    /// Cells of the placement grid (each with all its yaws).
    Cells,
}

impl Unit {
    /// The unit's name for people, plural.
    pub fn plural(self) -> &'static str {
        match self {
            Self::Robots => "robots",
            Self::Cells => "cells",
        }
    }
}

/// How far a comparison or a placement search is.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Progress {
    /// Finished.
    pub done: usize,
    /// In all.
    pub total: usize,
    /// Of what.
    pub unit: Unit,
    /// What is running now (robots, or cells as `(x, y)`).
    pub running: Vec<String>,
}

/// The progress of a comparison or a placement search, shared with whoever watches it (the
/// window's job, the command line's log).
#[derive(Default)]
pub struct Tally {
    state: Mutex<Progress>,
    log: Option<Box<dyn Fn(&str) + Send + Sync>>,
}

impl std::fmt::Debug for Tally {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tally")
            .field("state", &self.snapshot())
            .finish_non_exhaustive()
    }
}

impl Tally {
    /// A tally that also tells `log` a line as each item finishes ("NAME STATUS").
    pub fn with_log(log: impl Fn(&str) + Send + Sync + 'static) -> Self {
        Self {
            state: Mutex::default(),
            log: Some(Box::new(log)),
        }
    }

    fn with<R>(&self, f: impl FnOnce(&mut Progress) -> R) -> R {
        let mut s = self
            .state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        f(&mut s)
    }

    /// Starts counting `total` of `unit`.
    pub fn begin(&self, unit: Unit, total: usize) {
        self.with(|s| {
            *s = Progress {
                done: 0,
                total,
                unit,
                running: Vec::new(),
            }
        });
    }

    /// `what` has started.
    pub fn start(&self, what: &str) {
        self.with(|s| s.running.push(what.to_string()));
    }

    /// `what` has finished, with `status`.
    pub fn finish(&self, what: &str, status: &str) {
        let (done, total) = self.with(|s| {
            if let Some(i) = s.running.iter().position(|r| r == what) {
                s.running.remove(i);
            }
            s.done += 1;
            (s.done, s.total)
        });
        if let Some(log) = &self.log {
            log(&format!("{what} {status} ({done} of {total})"));
        }
    }

    /// Where it is now.
    pub fn snapshot(&self) -> Progress {
        self.with(|s| s.clone())
    }
}
