#!/usr/bin/env bash
# Exports the ONNX test models afresh with PyTorch (scripts/make-onnx-fixtures.py), checks that
# tract's outputs match torch's (tests/onnx.rs on the fresh export) and evaluates each model on
# a few chains. Not in .ci/run: torch from PyPI is ~3 GB with its CUDA libraries; the committed
# fixtures in tests/fixtures/onnx/ keep the same checks in CI without it.
#   scripts/onnx-torch-test.sh            # venv under the build folder, reused
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="$target/torch-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check "torch>=2.2,<2.6" "onnx>=1.15" numpy
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
"$venv/bin/python" scripts/make-onnx-fixtures.py "$out"
PLAYTABLE_ONNX_FIXTURES="$out" cargo test --locked --test onnx -- exported
cargo build --locked --bin playtable
bin="$target/debug/playtable"
for model in mlp cnn; do
  "$bin" eval --policy "onnx:$out/$model.onnx" --chains 3 --jobs 2 --record none --out "$out/eval-$model" >/dev/null
  echo "onnx:$model: $(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print('avg len', r['avg_len'], 'policy calls', r['policy_time']['calls'], 'p50 ms', round(1e3*r['policy_time']['p50_seconds'],3))" "$out/eval-$model/results.json")"
done
echo "onnx-torch-test: ok"
