#!/usr/bin/env bash
# The main job: build playtable, then evaluate the scripted expert on CALVIN's long-horizon
# protocol in scene D (100 chains here; `--chains 1000` is the full benchmark) and print the table.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
cargo build --release --locked
# The binary is where cargo put it (a shared CARGO_TARGET_DIR included); the results stay in
# this checkout.
bin="${CARGO_TARGET_DIR:-target}/release/playtable"
out=target/demo_eval
mkdir -p target
rm -rf "$out"
"$bin" eval --scene D --policy scripted --chains "${CHAINS:-100}" --out "$out"
echo "results: $out/results.json, per chain: $out/chains.jsonl"
