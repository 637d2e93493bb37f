#!/usr/bin/env bash
# The fastest playtable binary for this machine, with the same results as the release build:
# profile-guided (PGO), fat LTO and one codegen unit (Cargo's `dist` profile). About 20 minutes
# on 2 cores:
#
#   1. an instrumented build (its own folder, TARGET/pgo/gen),
#   2. a training run of what playtable spends its time on: `bench` with and without cameras
#      (one and two worlds per submission), a 12-chain expert evaluation and a 2-chain dataset,
#   3. the profile merged with the toolchain's llvm-profdata (`rustup component add
#      llvm-tools`, installed here when missing), and the optimized build
#      (TARGET/dist/playtable),
#   4. a check that it gives the release build's results bit for bit: `bench`'s checksum, a
#      16-chain evaluation's chains.jsonl, and every file of a one-chain dataset with both
#      cameras and depth (it builds the release CLI for that when missing).
#
# PGO and LTO change how the code is laid out and inlined, never what it computes (Rust does
# not reorder or fuse floating-point operations, and rapier runs with enhanced-determinism);
# step 4 is there to show it, not to hope it. docs/speed.md, "A profile-guided build", has what
# it measured.
# (`-Ctarget-cpu=native` on top was measured slower on a Zen 5 machine, and x86-64-v3 no faster
# there for 5% fewer instructions: docs/speed.md. RUSTFLAGS set by the caller apply to both builds.)
# Usage: scripts/build-pgo.sh [--skip-check]
set -euo pipefail
cd "$(dirname "$0")/.."

check=1
for arg in "$@"; do
  case "$arg" in
    --skip-check) check=0 ;;
    *) echo "build-pgo.sh: unknown option '$arg' (expected --skip-check)" >&2; exit 2 ;;
  esac
done

# The training run renders with the renderer users have: lavapipe, installed when missing.
./scripts/setup.sh

target="${CARGO_TARGET_DIR:-$PWD/target}"
work="$target/pgo"
sysroot="$(rustc --print sysroot)"
host="$(rustc -vV | sed -n 's/^host: //p')"
profdata="$sysroot/lib/rustlib/$host/bin/llvm-profdata"
if [ ! -x "$profdata" ]; then
  if ! command -v rustup > /dev/null; then
    echo "build-pgo.sh: no llvm-profdata at $profdata and no rustup to install it (the toolchain's llvm-tools component)" >&2
    exit 1
  fi
  rustup component add llvm-tools
fi

# The caller's own RUSTFLAGS are kept.
base_flags="${RUSTFLAGS:-}"

export LP_NUM_THREADS="${LP_NUM_THREADS:-0}"

echo "== 1/4: instrumented build (TARGET/pgo/gen)" >&2
rm -rf "$work/profiles" "$work/train"
mkdir -p "$work/profiles" "$work/train"
CARGO_TARGET_DIR="$work/gen" RUSTFLAGS="-Cprofile-generate=$work/profiles $base_flags" \
  cargo build --locked --profile dist --bin playtable
# The build scripts that just ran were instrumented too: keep only the training run's profiles.
rm -f "$work/profiles"/*.profraw
gen="$work/gen/dist/playtable"

echo "== 2/4: training run" >&2
"$gen" bench --scene D --render --worlds 1,2 --steps 1500 > /dev/null
"$gen" bench --scene D --steps 2000 > /dev/null
"$gen" eval --scene D --policy scripted --chains 12 --jobs 2 --render never \
  --out "$work/train/eval" > /dev/null
"$gen" dataset --scene D --chains 2 --jobs 2 --out "$work/train/dataset" > /dev/null

echo "== 3/4: optimized build (TARGET/dist/playtable)" >&2
"$profdata" merge -o "$work/merged.profdata" "$work/profiles"/*.profraw
RUSTFLAGS="-Cprofile-use=$work/merged.profdata $base_flags" \
  cargo build --locked --profile dist --bin playtable
fast="$target/dist/playtable"

if [ "$check" = 1 ]; then
  echo "== 4/4: the same results as the release build" >&2
  cargo build --locked --release --bin playtable
  release="$target/release/playtable"
  rm -rf "$work/check"
  mkdir -p "$work/check"
  checksum() { "$1" bench --scene D --steps 300 | sed -n 's/.*(checksum \(.*\))/\1/p'; }
  a="$(checksum "$release")"
  b="$(checksum "$fast")"
  if [ "$a" != "$b" ]; then
    echo "build-pgo.sh: bench checksums differ: release $a, optimized $b" >&2
    exit 1
  fi
  for bin in release fast; do
    "${!bin}" eval --scene D --policy scripted --chains 16 --jobs 2 --render never \
      --out "$work/check/eval-$bin" > /dev/null
    "${!bin}" dataset --scene D --chains 1 --jobs 1 --out "$work/check/dataset-$bin" > /dev/null
  done
  if ! cmp "$work/check/eval-release/chains.jsonl" "$work/check/eval-fast/chains.jsonl"; then
    echo "build-pgo.sh: the 16 chains differ between the release and the optimized build" >&2
    exit 1
  fi
  # results.json holds timings; every other file must be the same bytes.
  if ! diff -r -q -x results.json "$work/check/dataset-release" "$work/check/dataset-fast"; then
    echo "build-pgo.sh: the one-chain datasets differ between the release and the optimized build" >&2
    exit 1
  fi
  echo "same results: bench checksum $a, 16 chains, $(find "$work/check/dataset-fast" -type f | wc -l) dataset files" >&2
fi
echo "$fast"
