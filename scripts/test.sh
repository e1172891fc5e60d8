#!/usr/bin/env bash
# The whole test suite: every crate's unit tests (where it has them) and integration tests (one
# binary a crate, tests/suite), the CLI contract tests and a test-mode run of every benchmark.
# `--tests --benches` rather than `--all-targets`, which would also link an empty unit-test
# binary for every crate whose manifest says `test = false`.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/deps.sh
rpar_ensure_all
cargo test --workspace --tests --benches --locked "$@"
