#!/usr/bin/env bash
# The whole test suite: every crate's unit and integration tests, the CLI contract tests and a
# test-mode run of every benchmark.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/deps.sh
rpar_ensure_all
cargo test --workspace --all-targets --locked "$@"
