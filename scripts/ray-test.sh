#!/usr/bin/env bash
# examples/ray_eval.py on a local Ray cluster: N shards as Ray tasks through the Python package,
# merged with playtable.merge, checked byte-identical (chains.jsonl) to the same evaluation run
# by the CLI on one machine without shards. Needs PyPI (ray) the first time; the venv is kept
# under the build folder. Usage: scripts/ray-test.sh [CHAINS (default 12)] [SHARDS (default 3)]
set -euo pipefail
cd "$(dirname "$0")/.."
chains="${1:-12}"
shards="${2:-3}"
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="$target/ray-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check "maturin>=1.7,<2" "numpy>=1.21" "gymnasium>=1.1" "ray>=2.9"
export VIRTUAL_ENV="$venv"
export PATH="$venv/bin:$PATH"
(cd python && maturin develop --release --locked --quiet 2>&1 | grep -v "^📦\|^🔗\|^🐍\|^📡\|^✏️\|^🛠" || true)
cargo build --locked --release --bin playtable
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export XDG_RUNTIME_DIR="$work/xdg"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
# Ray's session files and its auth token (~/.ray) under the work folder, not /tmp/ray or $HOME.
export RAY_TMPDIR="$work/ray" HOME="$work/home"
mkdir -p "$RAY_TMPDIR" "$HOME"
started=$(date +%s)
"$venv/bin/python" examples/ray_eval.py --chains "$chains" --shards "$shards" --out "$work/ray-run"
echo "ray-test: $shards Ray tasks and the merge ran in $(($(date +%s) - started)) s"
"$target/release/playtable" eval --scene D --policy scripted --chains "$chains" --jobs 1 --record none --out "$work/single" > /dev/null
cmp "$work/ray-run/all/chains.jsonl" "$work/single/chains.jsonl"
echo "ray-test: merged chains.jsonl of $shards Ray tasks == the single-machine run ($chains chains, md5 $(md5sum < "$work/single/chains.jsonl" | cut -c1-32))"
