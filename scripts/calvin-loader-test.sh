#!/usr/bin/env bash
# calvin_agent's own DiskDataset (from mees/calvin) loads a small `playtable dataset` split,
# with and without language, and with the transforms its statistics.yaml sets.
# Not in .ci/run: it needs torch (PyPI's wheel is ~3 GB with its CUDA libraries) and a
# checkout of mees/calvin.
#   CALVIN_ROOT   a checkout of https://github.com/mees/calvin (default: cloned into the build folder)
#   TORCH_VENV    a virtualenv that has torch (default: one made in the build folder)
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
calvin="${CALVIN_ROOT:-$target/calvin}"
if [ ! -d "$calvin/calvin_models/calvin_agent" ]; then
  git clone --depth 1 https://github.com/mees/calvin "$calvin"
fi
venv="${TORCH_VENV:-$target/torch-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q torch
fi
# calvin_agent's loaders import omegaconf and pyhash (FNV for validation window sizes).
"$venv/bin/python" -m pip install -q --disable-pip-version-check "numpy" "omegaconf>=2.1"
if ! "$venv/bin/python" -c "import pyhash" 2>/dev/null; then
  "$venv/bin/python" -m pip install -q --disable-pip-version-check pyhash 2>/dev/null || {
    # pyhash no longer builds on current Pythons; calvin_agent uses only its fnv1_32.
    site=$("$venv/bin/python" -c "import site; print(site.getsitepackages()[0])")
    cat > "$site/pyhash.py" <<'PY'
"""Stand-in for pyhash (which no longer builds): the one function calvin_agent uses."""
def fnv1_32():
    def h(s):
        x = 0x811C9DC5
        for b in s.encode():
            x = (x * 0x01000193) & 0xFFFFFFFF
            x ^= b
        return x
    return h
PY
  }
fi
cargo build --locked --release --bin playtable
bin="$target/release/playtable"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Embeddings for every instruction (a stand-in for a sentence model: any fixed vectors will do
# for the loader).
"$bin" tasks list --json | "$venv/bin/python" -c '
import json, sys
tasks = json.load(sys.stdin)
sentences = sorted({s for t in tasks for s in [t["instruction"], *t["variants"]]})
print(json.dumps({s: [float(len(s)), float(i)] + [0.0] * 382 for i, s in enumerate(sentences)}))
' > "$work/emb.json"
XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$work}" "$bin" dataset --chains 3 --validation 1 --out "$work/d" --lang-embeddings "$work/emb.json"
"$venv/bin/python" scripts/calvin-loader-check.py "$work/d" "$calvin"
