#!/usr/bin/env bash
# The HTML report in a real browser: two short evaluations (the scripted expert as the
# baseline, the random policy failing with its failures recorded), then report.html checked
# in headless chromium with playwright against the runs' files (scripts/report-check.py).
# Installs chromium (scripts/setup.sh --browser) and playwright (PyPI, into the build folder's
# venv; it drives the system chromium, no browser download). Writes the screenshot to
# $REPORT_SCREENSHOT when set.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh --browser
target="${CARGO_TARGET_DIR:-$PWD/target}"
venv="$target/python-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check "playwright>=1.40,<2"
bin="${PLAYTABLE_BIN:-$target/debug/playtable}"
[ -x "$bin" ] || cargo build --locked --bin playtable
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$bin" eval --policy scripted --chains 3 --record none --jobs 2 --out "$work/base" >/dev/null
"$bin" eval --policy random --chains 3 --jobs 2 --out "$work/run" >/dev/null
# The page eval wrote, then the one `playtable report` writes against the baseline.
"$venv/bin/python" scripts/report-check.py "$work/run"
"$bin" report "$work/run" --baseline "$work/base/results.json" >/dev/null
shot=()
[ -n "${REPORT_SCREENSHOT:-}" ] && shot=(--screenshot "$REPORT_SCREENSHOT")
"$venv/bin/python" scripts/report-check.py "$work/run" --baseline "$work/base" "${shot[@]}"
