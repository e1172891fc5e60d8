//! rpar_markers's integration tests as one test binary (one link instead of one per file): each
//! module is one area, run with `cargo test -p rpar_markers --test suite AREA::`.

mod actions;
mod margin;
mod mouse;
