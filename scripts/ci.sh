#!/usr/bin/env bash
# Runs exactly what CI runs (.ci/run calls this): formatting, lints, the test suite and the doc
# tests. Needs only the Rust toolchain (cargo-nextest is installed when missing). clippy
# --all-targets type-checks the benchmarks and examples too; their release build is left to
# `cargo bench` (it doubled CI's time on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
export RUSTDOCFLAGS="${RUSTDOCFLAGS:--D warnings}"

step() { printf '\n=== %s ===\n' "$*"; }

if ! command -v cargo-nextest >/dev/null 2>&1; then
  step "installing cargo-nextest"
  cargo install cargo-nextest --locked
fi

step "format"
cargo fmt --all -- --check
step "clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
step "tests (the README's test command)"
cargo nextest run --workspace --locked --no-fail-fast
step "doc tests"
cargo test --workspace --doc --locked
echo
echo "ci: all checks passed"
