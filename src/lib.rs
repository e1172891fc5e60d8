//! The rpar application as a library: the assembly of the Bevy app
//! from the plugin crates ([`app`]), the window session's save, load and export ([`session`]),
//! shared by the `rpar` binary and the tests. Running scenes, comparing robots and searching
//! placements, with the files they write, are the Bevy-free runner's (`rpar_run`).

pub mod app;
pub mod error;
pub mod png;
pub mod scene_apply;
pub mod scene_source;
pub mod session;

pub use rpar_run::{ImageError, export, plot};
