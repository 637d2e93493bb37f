#!/usr/bin/env bash
# Installs the system packages playtable needs on Debian/Ubuntu, when they are missing.
# The renderer uses Mesa's software rasterizers when there is no GPU: lavapipe (Vulkan) and
# llvmpipe (GL/EGL). With --browser also chromium, which the report's browser test
# (scripts/report-test.sh) drives; with --profiling valgrind, which
# scripts/step_instructions.py runs. Safe to run repeatedly; does nothing when everything is
# present.
set -euo pipefail

packages=(libvulkan1 mesa-vulkan-drivers libegl1 libgl1-mesa-dri)
for option in "$@"; do
  case "$option" in
    --browser) packages+=(chromium) ;;
    --profiling) packages+=(valgrind) ;;
    *) echo "setup: unknown option $option (expected --browser or --profiling)" >&2; exit 2 ;;
  esac
done
missing=()
if command -v dpkg-query >/dev/null 2>&1; then
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
