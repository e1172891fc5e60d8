//! The rpar application as a library: the assembly of the Bevy app
//! from the plugin crates ([`app`]), the window session's save, load and export ([`session`]),
//! shared by the `rpar` binary and the tests.

pub mod app;
pub mod error;
pub mod export;
pub mod plot;
pub mod png;
pub mod scene_apply;
pub mod session;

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
