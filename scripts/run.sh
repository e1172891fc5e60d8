#!/usr/bin/env bash
# The main job: builds rpar (release) and runs it. Without arguments it runs the headless demo;
# any arguments are passed to rpar (for example `scripts/run.sh kin fk --q 0,0,0,0,0,0`).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/deps.sh
rpar_ensure_all
# `cargo run` finds the binary wherever CARGO_TARGET_DIR puts it.
exec cargo run --release --locked --bin rpar -- "$@"
