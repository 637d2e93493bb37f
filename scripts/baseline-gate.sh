#!/usr/bin/env bash
# The learned baselines as a CI gate: baselines/state.onnx and baselines/vision.onnx (networks
# trained on the expert's generated demonstrations; baselines/README.md says how they were
# made) evaluated on a fixed subset of the 1000-chain list, failing with status 4 when an
# average length drops under its gate. A change to the simulator that breaks what a learned
# policy learned (the physics, the observations, the action scaling, the task checks) fails
# the build here even when the scripted expert, which reads the true state and replans, still
# succeeds; the vision model also fails it when the images change their look (a texture or a
# draw-order change took the vision model before from 0.72 to 0.24 unnoticed).
#   GATE_CHAINS  chains for the state model (default 64: about 2 minutes in a debug build on 2 cores)
#   GATE_AVG_LEN its gate (default 2.0; the model scores 2.391 there, baselines/README.md)
#   GATE_VISION_CHAINS  chains for the vision model, both cameras rendered (default 32: about
#                       a minute in a debug build on 2 cores)
#   GATE_VISION_AVG_LEN its gate (default 1.0; the model scores 1.219 there)
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
bin="${PLAYTABLE_BIN:-$target/debug/playtable}"
[ -x "$bin" ] || cargo build --locked --bin playtable
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$bin" eval --policy onnx:baselines/state.onnx --chains "${GATE_CHAINS:-64}" --jobs 2 --record none \
  --out "$work/run" --fail-under "avg_len=${GATE_AVG_LEN:-2.0}"
"$bin" eval --policy onnx:baselines/vision.onnx --chains "${GATE_VISION_CHAINS:-32}" --jobs 2 --record none \
  --out "$work/vision" --fail-under "avg_len=${GATE_VISION_AVG_LEN:-1.0}"
