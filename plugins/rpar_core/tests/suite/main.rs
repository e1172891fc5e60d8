//! rpar_core's integration tests as one test binary (one link instead of one per file): each
//! module is one area, run with `cargo test -p rpar_core --test suite AREA::`.

mod cfv;
mod cfv_edits;
mod cfv_field;
mod common;
mod curve;
mod dynamics;
mod follow;
mod kinematics;
mod plan;
mod program;
mod program_controllers;
mod register;
mod robot_files;
mod teach;
mod tracking;
mod urdf;
