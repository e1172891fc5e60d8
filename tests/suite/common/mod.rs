//! Helpers shared by the end-to-end tests of the `rpar` binary.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

/// Runs `rpar` with `args`: exit code, stdout and stderr.
pub fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rpar"))
        .args(args)
        .output()
        .expect("run rpar");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// Runs `rpar` and parses its stdout as one JSON object (`Null` when empty or not JSON).
pub fn run_json(args: &[&str]) -> (i32, Value, String) {
    let (code, stdout, stderr) = run(args);
    let json = serde_json::from_str(stdout.trim()).unwrap_or(Value::Null);
    (code, json, stderr)
}

/// A path in this test binary's own temporary folder.
pub fn tmp(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rpar-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp dir");
    d.join(name)
}
