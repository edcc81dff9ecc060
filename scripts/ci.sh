#!/usr/bin/env bash
# Runs exactly what CI runs (.ci/run calls this): formatting, lints, unused dependencies, the
# test suite and the doc tests. Needs only the Rust toolchain (cargo-nextest and cargo-machete
# are installed when missing). clippy --all-targets type-checks the benchmarks and examples
# too; their release build is left to `cargo bench` (it doubled CI's time on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
export RUSTDOCFLAGS="${RUSTDOCFLAGS:--D warnings}"

step() { printf '\n=== %s ===\n' "$*"; }

if ! command -v cargo-nextest >/dev/null 2>&1; then
  step "installing cargo-nextest"
  cargo install cargo-nextest --locked
fi

# 0.9.1: the last cargo-machete that builds with this toolchain (0.10 needs a newer rustc)
MACHETE_VERSION="0.9.1"
if ! cargo machete --version 2>/dev/null | grep -q "$MACHETE_VERSION"; then
  step "installing cargo-machete $MACHETE_VERSION"
  cargo install cargo-machete --locked --version "$MACHETE_VERSION"
fi

step "format"
cargo fmt --all -- --check
step "clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
step "unused dependencies (each crate's Cargo.toml lists what it uses)"
# exits non-zero on any finding; a true false positive goes in that crate's
# [package.metadata.cargo-machete] ignored = [...], with a comment saying why
cargo machete
step "tests (the README's test command)"
cargo nextest run --workspace --locked --no-fail-fast
step "doc tests"
cargo test --workspace --doc --locked
echo
echo "ci: all checks passed"
