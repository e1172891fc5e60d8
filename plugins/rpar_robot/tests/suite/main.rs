//! rpar_robot's integration tests as one test binary (one link instead of one per file): each
//! module is one area, run with `cargo test -p rpar_robot --test suite AREA::`.

mod robot;
