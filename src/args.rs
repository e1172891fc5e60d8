//! The command line's argument helpers, shared by every verb: lists of numbers and joints
//! parsed with the option named in errors, and one JSON object printed. A leaf: it uses no
//! other module of the app but the error type.

use rpar_core::Joints;
use serde::Serialize;

use crate::CliError;

/// Prints one JSON object on stdout.
pub fn print_json<T: Serialize>(value: &T) -> Result<(), CliError> {
    let text = serde_json::to_string(value)?;
    println!("{text}");
    Ok(())
}

/// Parses a comma-separated list of numbers, naming the option in errors.
pub fn parse_list(option: &str, text: &str, expected: usize) -> Result<Vec<f64>, CliError> {
    let values: Result<Vec<f64>, _> = text.split(',').map(|s| s.trim().parse::<f64>()).collect();
    let values = values.map_err(|e| {
        CliError::bad_input(format!(
            "{option} \"{text}\": {e}; expected {expected} comma-separated numbers"
        ))
    })?;
    if values.len() != expected {
        return Err(CliError::bad_input(format!(
            "{option} \"{text}\": expected {expected} comma-separated numbers, found {}",
            values.len()
        )));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(CliError::bad_input(format!(
            "{option} \"{text}\": every number must be finite"
        )));
    }
    Ok(values)
}

/// Parses `--q`-style joint lists of `n` values.
pub fn parse_joints(option: &str, text: &str, n: usize) -> Result<Joints, CliError> {
    let v = parse_list(option, text, n)?;
    Ok(Joints::from_slice(&v))
}
