//! `rpar`: the command-line entry point. Each verb runs one stage of the RPAR method and prints
//! one JSON object on stdout; errors go to stderr with a non-zero exit code.

mod cfv_cmd;
mod cli;
mod curve_cmd;
mod demo;
mod kin;
mod plan_cmd;
mod run_cmd;
mod track_cmd;
mod view_cmd;

use std::process::ExitCode;

use clap::Parser;

/// Exit code for bad input (malformed arguments or files).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code for a well-posed request without a solution (unreachable pose, no path).
pub const EXIT_NO_SOLUTION: u8 = 3;

/// A failure of a command: its message and exit code.
#[derive(Debug)]
pub struct CliError {
    /// What went wrong, for stderr.
    pub message: String,
    /// The process exit code.
    pub code: u8,
}

impl CliError {
    /// Bad input (exit 2).
    pub fn bad_input(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            code: EXIT_BAD_INPUT,
        }
    }
}

impl<E: std::fmt::Display> From<E> for CliError {
    fn from(e: E) -> Self {
        Self::bad_input(e.to_string())
    }
}

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rpar: {}", e.message);
            ExitCode::from(e.code)
        }
    }
}
