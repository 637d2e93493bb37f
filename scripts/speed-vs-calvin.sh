#!/usr/bin/env bash
# playtable's step with both cameras against CALVIN's on this machine, each alone on one
# pinned core, a few minutes apart (scripts/speed_vs_calvin.py says how): the "100x CALVIN"
# of issue #17 as a ratio the machine's speed cancels out of. Sets CALVIN up first
# (scripts/calvin-setup.sh) and builds the release CLI. About 2 minutes a round.
# Usage: scripts/speed-vs-calvin.sh [ROUNDS (default 2)] [more speed_vs_calvin.py options]
# The release build is always timed; `--playtable BIN` times BIN beside it in the same rounds
# (e.g. scripts/build-pgo.sh's target/dist/playtable).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-2}"
shift || true
mapfile -t calvin < <(./scripts/calvin-setup.sh)
target="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --locked --release --bin playtable
python3 scripts/speed_vs_calvin.py --calvin-python "${calvin[0]}" --calvin-env "${calvin[1]}" \
  --playtable "$target/release/playtable" --rounds "$rounds" "$@"
