#!/usr/bin/env bash
# The learned state baseline as a CI gate: baselines/state.onnx (a network trained on the
# expert's generated demonstrations; baselines/README.md says how it was made) evaluated on
# a fixed subset of the 1000-chain list, failing with status 4 when its average length drops
# under the gate. A change to the simulator that breaks what a learned policy learned (the
# physics, the observations, the action scaling, the task checks) fails the build here even
# when the scripted expert, which reads the true state and replans, still succeeds.
#   GATE_CHAINS  chains to evaluate (default 64: about 2 minutes in a debug build on 2 cores)
#   GATE_AVG_LEN the gate (default 2.0; the model scores 2.438 there, baselines/README.md)
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
bin="${PLAYTABLE_BIN:-$target/debug/playtable}"
[ -x "$bin" ] || cargo build --locked --bin playtable
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$bin" eval --policy onnx:baselines/state.onnx --chains "${GATE_CHAINS:-64}" --jobs 2 --record none \
  --out "$work/run" --fail-under "avg_len=${GATE_AVG_LEN:-2.0}"
