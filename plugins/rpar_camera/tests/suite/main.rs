//! rpar_camera's integration tests as one test binary (one link instead of one per file): each
//! module is one area, run with `cargo test -p rpar_camera --test suite AREA::`.

mod feed;
mod projection;
