#!/usr/bin/env bash
# The baselines' training scripts end to end at toy size (python/tests/test_train.py): a 2-chain
# dataset, a few epochs of the state and the vision baseline, the loss goes down, each exported
# model loads in playtable and gives finite actions for every step of a chain; training is
# seeded. Not in .ci/run: it needs torch and onnx (PyPI's torch is ~3 GB), so the CI venv skips
# that file.
#   TORCH_VENV  a virtualenv with torch and onnx (default: one made in the build folder)
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="${TORCH_VENV:-$target/torch-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q torch onnx
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check "pytest>=7" onnx
cargo build --locked --release --bin playtable
export PLAYTABLE_BIN="$target/release/playtable"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$work}"
"$venv/bin/python" -m pytest -q --basetemp "$work/pytest" python/tests/test_train.py "$@"
