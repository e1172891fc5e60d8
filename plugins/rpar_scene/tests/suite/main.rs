//! rpar_scene's integration tests as one test binary (one link instead of one per file): each
//! module is one area, run with `cargo test -p rpar_scene --test suite AREA::`.

mod scene;
