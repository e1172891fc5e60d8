//! The rpar application as a library: scene files ([`scene`]) and the assembly of the Bevy app
//! from the plugin crates ([`app`]), shared by the `rpar` binary and the tests.

pub mod app;
pub mod plot;
pub mod png;
pub mod scene;
