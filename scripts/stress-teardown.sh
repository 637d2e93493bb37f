#!/usr/bin/env bash
# The long version of tests/hardening.rs::concurrent_recorded_evals_all_exit_cleanly (issue:
# heap corruption at exit under load): ROUNDS rounds of four concurrent recorded scripted-expert
# evaluations with two workers each, half of them with --vary; prints every non-zero exit and
# "F of N failed". Usage: scripts/stress-teardown.sh [ROUNDS] (default 10; release build).
set -uo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-10}
cargo build --release --locked -q || exit 1
bin="${CARGO_TARGET_DIR:-target}/release/playtable"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fails=0
total=0
for r in $(seq 1 "$rounds"); do
  pids=()
  for k in 1 2 3 4; do
    vary=()
    [ $((k % 2)) -eq 0 ] && vary=(--vary)
    "$bin" eval --policy scripted --chains 2 --record all --jobs 2 "${vary[@]}" \
      --out "$dir/r$r-$k" >"$dir/r$r-$k.log" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do
    wait "$p"
    rc=$?
    total=$((total + 1))
    if [ "$rc" -ne 0 ]; then
      fails=$((fails + 1))
      echo "round $r: exit $rc"
    fi
  done
done
echo "$fails of $total failed"
[ "$fails" -eq 0 ]
