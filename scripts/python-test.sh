#!/usr/bin/env bash
# Builds the Python package into a virtualenv under the build folder and runs its tests.
# Needs PyPI (maturin, numpy, gymnasium, pytest, websockets, msgpack, openpi-client) the first time; later runs reuse the venv.
# PLAYTABLE_BIN names the CLI the tests compare against (default: the debug build).
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="$target/python-venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check \
  "maturin>=1.7,<2" "numpy>=1.21" "gymnasium>=1.1" "pytest>=7" "websockets>=13" "msgpack>=1"
# openpi's client, for the remote-policy tests (its msgpack_numpy is what openpi servers speak).
# Without its dependencies: it pins numpy<2 and dm-tree, which its msgpack_numpy does not use.
"$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps "openpi-client==0.1.2"
export VIRTUAL_ENV="$venv"
export PATH="$venv/bin:$PATH"
(cd python && maturin develop --locked --quiet 2>&1 | grep -v "^📦\|^🔗\|^🐍\|^📡" || true)
"$venv/bin/python" -c "import playtable, sys; print('playtable', playtable.__version__, 'for Python', sys.version.split()[0])"
export PLAYTABLE_BIN="${PLAYTABLE_BIN:-$target/debug/playtable}"
[ -x "$PLAYTABLE_BIN" ] || cargo build --locked --bin playtable
# Temporary files under the build folder, not /tmp (pytest keeps its last three runs there:
# the dataset tests alone write ~0.6 GB a run); kept when a test fails, removed otherwise.
basetemp="$target/pytest-tmp"
"$venv/bin/python" -m pytest -q --basetemp "$basetemp" python/tests "$@"
rm -rf "$basetemp"
