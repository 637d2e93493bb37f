#!/usr/bin/env bash
# docs/ci.md's Slurm job-array recipe, run for real: installs Debian's slurm-wlm and munge if
# missing (root), starts a private single-node cluster (munged, slurmctld, slurmd, all state in
# a temporary folder, stopped and removed at exit), submits the documented array over N shards,
# merges with `playtable eval merge` and checks the merged chains.jsonl is byte-identical to the
# same evaluation run on one machine without shards.
# Usage: scripts/slurm-test.sh [CHAINS (default 40)] [SHARDS (default 4)]
set -euo pipefail
cd "$(dirname "$0")/.."
chains="${1:-40}"
shards="${2:-4}"
if ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null; then
  if [ "$(id -u)" != 0 ]; then
    echo "slurm-test: slurm-wlm and munge are missing and installing them needs root" >&2
    exit 1
  fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge > /dev/null
fi
target="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --locked --release --bin playtable
bin="$target/release/playtable"

work=$(mktemp -d)
chmod 755 "$work"
cleanup() {
  [ -f "$work/slurmd.pid" ] && kill "$(cat "$work/slurmd.pid")" 2> /dev/null || true
  [ -f "$work/slurmctld.pid" ] && kill "$(cat "$work/slurmctld.pid")" 2> /dev/null || true
  [ -f "$work/munged.pid" ] && kill "$(cat "$work/munged.pid")" 2> /dev/null || true
  sleep 1
  rm -rf "$work"
}
trap cleanup EXIT
export XDG_RUNTIME_DIR="$work/xdg"
mkdir -p "$XDG_RUNTIME_DIR" "$work/munge" "$work/spool" "$work/state" "$work/results"
chmod 700 "$XDG_RUNTIME_DIR" "$work/munge"

# munge with its own key and socket: nothing of the machine's own munge is used or changed.
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
munged --force --key-file="$work/munge/munge.key" --socket="$work/munge/socket" \
  --pid-file="$work/munged.pid" --seed-file="$work/munge/seed" --log-file="$work/munge/log"

host=$(hostname -s)
cpus=$(nproc)
cat > "$work/slurm.conf" << EOF
ClusterName=playtable-test
SlurmctldHost=$host
SlurmUser=$(id -un)
SlurmdUser=$(id -un)
AuthType=auth/munge
AuthInfo=socket=$work/munge/socket
CredType=cred/munge
SlurmctldPort=$((20000 + RANDOM % 10000))
SlurmdPort=$((30000 + RANDOM % 10000))
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$work/slurm.conf"
slurmctld -c
slurmd
for _ in $(seq 60); do
  sinfo -h -o %T 2> /dev/null | grep -q idle && break
  sleep 1
done
sinfo -h -o "%P %D %T" | grep -q idle || {
  echo "slurm-test: the node never came up" >&2
  cat "$work/slurmctld.log" "$work/slurmd.log" >&2
  exit 1
}

# The array script of docs/ci.md, with this run's sizes.
cat > "$work/array.sh" << EOF
#!/bin/bash
#SBATCH --array=0-$((shards - 1))
#SBATCH --cpus-per-task=1
#SBATCH --output=$work/results/slurm-%a.log
export XDG_RUNTIME_DIR=$XDG_RUNTIME_DIR
"$bin" eval --scene D --policy scripted --chains $chains --jobs "\$SLURM_CPUS_PER_TASK" \\
  --shard env:SLURM_ARRAY_TASK_ID/env:SLURM_ARRAY_TASK_COUNT \\
  --record none --out "$work/results/shard-\$SLURM_ARRAY_TASK_ID"
EOF
started=$(date +%s)
sbatch --wait --chdir="$work" "$work/array.sh"
echo "slurm-test: the array of $shards shards ran in $(($(date +%s) - started)) s"
"$bin" eval merge "$work"/results/shard-* --out "$work/results/all"
"$bin" eval --scene D --policy scripted --chains "$chains" --jobs 1 --record none --out "$work/single" > /dev/null
cmp "$work/results/all/chains.jsonl" "$work/single/chains.jsonl"
echo "slurm-test: merged chains.jsonl of $shards Slurm shards == the single-machine run ($chains chains, md5 $(md5sum < "$work/single/chains.jsonl" | cut -c1-32))"
