//! rpar_ui's panel tests as one test binary: each panel drawn from plain state in egui's own test
//! harness (`egui_kittest`), its buttons clicked by their labels, and the messages it asks for
//! checked.

mod compare;
mod margin;
mod planner;
mod plots;
mod register;
mod steps;
