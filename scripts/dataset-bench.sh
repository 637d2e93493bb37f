#!/usr/bin/env bash
# Dataset generation speed and size: `playtable dataset` (release) over N chains (default 20)
# with both cameras and depth written, on all cores; prints frames/s, bytes per frame and the
# peak memory. Usage: scripts/dataset-bench.sh [CHAINS] [extra dataset options...]
set -euo pipefail
cd "$(dirname "$0")/.."
chains="${1:-20}"
shift || true
target="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --locked --release --bin playtable
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$work}"
/usr/bin/time -f "peak memory: %M KB" "$target/release/playtable" dataset --chains "$chains" --out "$work/d" "$@"
du -sh "$work/d"
