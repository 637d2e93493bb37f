#!/usr/bin/env bash
# The state baseline's training script end to end at toy size: a 2-chain dataset, a few epochs,
# the loss goes down, the exported model loads in playtable and gives finite actions for every
# step of a chain. Not in .ci/run: it needs torch and onnx (PyPI's torch is ~3 GB).
#   TORCH_VENV  a virtualenv with torch and onnx (default: one made in the build folder)
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="${TORCH_VENV:-$target/torch-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q torch onnx
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check "gymnasium>=0.29" onnx
cargo build --locked --release --bin playtable
bin="$target/release/playtable"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$work}"
"$bin" dataset --chains 2 --validation 0 --no-depth --out "$work/d" > /dev/null
"$bin" tasks list --json | "$venv/bin/python" -c 'import json,sys; print(json.dumps([t["name"] for t in json.load(sys.stdin)]))' > "$work/d/tasks.json"
"$venv/bin/python" examples/train/train_state.py "$work/d" --out "$work/m.onnx" --epochs 8 --hidden 64 --batch 32 | tee "$work/log"
"$venv/bin/python" - "$work/log" <<'PY'
import re, sys
losses = [float(x) for x in re.findall(r"loss ([0-9.]+)", open(sys.argv[1]).read())]
assert len(losses) == 8 and losses[-1] < 0.7 * losses[0], f"the loss did not go down: {losses}"
print(f"loss {losses[0]:.4f} -> {losses[-1]:.4f}")
PY
# A whole chain with the exported model: the ONNX runtime fails the run on a non-finite output
# (tests/onnx.rs), so a finished run means every action was finite. (A toy model may still
# drive the arm into a blow-up: the chain then ends as `unstable`, which is not an error.)
"$bin" eval --policy "onnx:$work/m.onnx" --chains 1 --record none --out "$work/e" > /dev/null
"$venv/bin/python" - "$work/e/chains.jsonl" <<'PY'
import json, sys
chains = [json.loads(l) for l in open(sys.argv[1])]
assert len(chains) == 1 and sum(chains[0]["steps"]) > 0, chains
print(f"the exported model ran {sum(chains[0]['steps'])} steps of chain 0 with finite actions")
PY
