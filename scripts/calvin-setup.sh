#!/usr/bin/env bash
# CALVIN's own environment beside playtable, for the scripts that run it (calvin_rollout.py,
# block_streams.py, calvin_speed.py, speed_vs_calvin.py): a virtualenv with pybullet 3.2.7 and
# calvin_env's requirements, and a checkout of mees/calvin_env at 797142c, both under the build
# folder like the Python package's venv. Needs PyPI and the calvin_env repository the first
# time (CALVIN_ENV_GIT: a URL or a local clone to clone from, default GitHub's); later runs
# reuse both. Prints the two paths (the venv's python, the checkout) on stdout.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="$target/calvin-venv"
checkout="$target/calvin_env"
src="${CALVIN_ENV_GIT:-https://github.com/mees/calvin_env}"
mkdir -p "$target"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check pybullet==3.2.7 numpy hydra-core \
  omegaconf gitpython gym numpy-quaternion scipy opencv-python-headless matplotlib hydra-colorlog
if [ ! -d "$checkout/.git" ]; then
  git clone -q "$src" "$checkout"
fi
# calvin_env asks git for its commit, so the checkout stays a git repository.
git -C "$checkout" checkout -q 797142c
echo "$venv/bin/python"
echo "$checkout"
