#!/usr/bin/env bash
# The main job: builds rpar and runs it. Without arguments it opens the default scene in a window
# (with no display: the headless tour and a screenshot); any arguments are passed to rpar (for
# example `scripts/run.sh kin fk --q 0,0,0,0,0,0`).
#
# It builds the `test` profile, the one build the test suite (scripts/test.sh) reuses, so running
# both builds once: rpar's core and tracking are optimised as in release there (the planner runs
# within a few percent of release), the dependencies that run hot are optimised, the rest are not
# (see Cargo.toml). `cargo build --release` makes a release build for timing.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/deps.sh
rpar_ensure_all
# The capture helper, which rpar starts beside itself for a camera or a video (it alone loads
# OpenCV's videoio; see plugins/rpar_tracking/src/capture.rs). `cargo run` finds the binary
# wherever CARGO_TARGET_DIR puts it.
cargo build --profile test --locked --bin rpar-capture
exec cargo run --profile test --locked --bin rpar -- "$@"
