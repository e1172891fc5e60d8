//! The rpar application as a library: scene files ([`scene`]), the assembly of the Bevy app
//! from the plugin crates ([`app`]), the window session's save, load and export ([`session`]),
//! shared by the `rpar` binary and the tests.

pub mod app;
pub mod export;
pub mod plot;
pub mod png;
pub mod scene;
pub mod session;
