#!/usr/bin/env bash
# `playtable dataset --format lerobot`: a small dataset written through lerobot's own writer and
# opened with lerobot's own LeRobotDataset(repo_id, root=DIR); frames read back equal the
# CALVIN-format frames they came from (scripts/lerobot-check.py).
# Not in .ci/run: lerobot needs torch (PyPI's wheel is ~3 GB with its CUDA libraries).
#   LEROBOT_VENV  a virtualenv with lerobot (default: one made in the build folder with
#                 `pip install lerobot`)
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="${LEROBOT_VENV:-$target/lerobot-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q lerobot
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check "gymnasium>=0.29"
cargo build --locked --release --bin playtable
bin="$target/release/playtable"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# playtable's Python package from this checkout (its native module is built by maturin in
# scripts/python-test.sh; here it is put on the path).
if [ ! -e python/playtable/_playtable.abi3.so ]; then
  "$venv/bin/python" -m pip install -q "maturin>=1.7,<2"
  (cd python && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release --locked --quiet)
fi
export PYTHONPATH="$PWD/python${PYTHONPATH:+:$PYTHONPATH}"
XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$work}" PLAYTABLE_PYTHON="$venv/bin/python" \
  "$bin" dataset --format lerobot --chains 3 --validation 1 --out "$work/d" 2>/dev/null
"$venv/bin/python" scripts/lerobot-check.py "$work/d" "$work/d/lerobot"
