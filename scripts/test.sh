#!/usr/bin/env bash
# The whole test suite: system packages, formatting, lints, every Rust test of the workspace,
# then the Python package's tests (built with maturin into a venv under the build folder), the
# HTML report's check in headless chromium and the learned baseline's gate.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
# lavapipe warns on every start without a runtime dir; a private one, removed at the end.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
  XDG_RUNTIME_DIR="$(mktemp -d)"
  chmod 700 "$XDG_RUNTIME_DIR"
  export XDG_RUNTIME_DIR
  trap 'rm -rf "$XDG_RUNTIME_DIR"' EXIT
fi
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# The Python extension cannot link into a Rust test binary; scripts/python-test.sh tests it.
cargo test --workspace --exclude playtable-python --locked
./scripts/python-test.sh
# report.html in a real browser (headless chromium).
./scripts/report-test.sh
# The committed learned baselines must keep their scores on fixed chain subsets.
./scripts/baseline-gate.sh
