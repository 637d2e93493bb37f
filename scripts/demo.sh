#!/usr/bin/env bash
# The main job, as far as it exists today: build playtable, describe scene D, run a short
# scripted rollout on it and time the control step.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
cargo build --release --locked
bin=target/release/playtable
"$bin" info --scene D
"$bin" rollout --scene D --actions examples/actions/demo.jsonl --out target/demo_rollout.jsonl
echo "wrote target/demo_rollout.jsonl ($(wc -l < target/demo_rollout.jsonl) steps)"
"$bin" bench --scene D --steps 2000
