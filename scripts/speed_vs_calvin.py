#!/usr/bin/env python3
"""playtable against CALVIN on one machine within minutes: the speed ratio issue #17 asks for
("100x CALVIN"), measured so that the machine's hour-to-hour speed cancels out.

    python3 scripts/speed_vs_calvin.py --calvin-env target/calvin_env \\
        --calvin-python target/calvin-venv/bin/python \\
        [--rounds 2] [--calvin-steps 150] [--playtable-runs 3] [--worlds 1]
        [--playtable target/release/playtable] [--json]

Each round, on each core in turn: CALVIN's `env.step()` with both cameras
(`scripts/calvin_speed.py`: scene D, static 200x200 and gripper 84x84 through pybullet's EGL
plugin on llvmpipe), then `playtable bench --render` a few times, then CALVIN's step with
cameras again (the mean of the two is compared) and without them, each pinned to that core
and alone on the machine. Run at once on the two cores they slow each other down (playtable's
step took ~20% longer beside CALVIN: shared cache), and the ratio would measure that instead. Both are
per-core figures: Mesa renders in the calling thread for playtable (`LP_NUM_THREADS=0`, as its
CLI sets it) and llvmpipe's threads share the one core CALVIN is pinned to.

With `--worlds K` playtable steps K worlds in lockstep and renders all their cameras in one
submission (issue #17's "many worlds per worker"); its figure is then per world-step.

`--playtable` may be given more than once (say the release build and `scripts/build-pgo.sh`'s):
each round then runs every binary between the same two CALVIN runs, in turn first and last from
one round to the next, so the builds are compared with each other at the same minute as well
as with CALVIN, and a summary line is printed per binary.

Prints, per round and core (with the time it started: the ratio moves with the machine's
hour), CALVIN's mean ms per step and the mean of playtable's runs' means,
for the step with both cameras and for the control step without them (playtable's: IK, four
physics steps, observation vectors and a task check; CALVIN's: its IK, eight physics steps and
its observation), and the ratios. `scripts/speed-vs-calvin.sh` makes CALVIN's Python and
checkout (`scripts/calvin-setup.sh`), builds the CLI and runs this; this script needs the
standard library only.
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROW = re.compile(
    r"^\|\s*\*{0,2}([^|*]+?)\*{0,2}\s*\|\s*([\d.]+)\s*\|\s*([\d.]+)\s*\|\s*([\d.]+)\s*\|\s*([\d.]+)\s*\|"
)


def bench_means(text):
    """The `control step` row's mean and the `step + both cameras` row's mean per world-step
    of one `bench --render` run."""
    rows = {}
    for line in text.splitlines():
        m = ROW.match(line)
        if m:
            rows.setdefault(m.group(1).strip(), float(m.group(5)))
    try:
        return rows["control step"], rows["step + both cameras"]
    except KeyError:
        sys.exit(f"speed_vs_calvin: unexpected `playtable bench --render` output:\n{text[-2000:]}")


def calvin_run(args, core, cameras):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(args.calvin_env).resolve()) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run(
        [
            "taskset", "-c", str(core), args.calvin_python,
            str(ROOT / "scripts" / "calvin_speed.py"), "--calvin-env", args.calvin_env,
            "--cameras", cameras, "--steps", str(args.calvin_steps), "--json",
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    if r.returncode != 0:
        sys.exit(f"speed_vs_calvin: calvin_speed.py failed:\n{r.stderr[-3000:]}")
    # pybullet's C side prints to the same stdout (EGL, GL strings): take the JSON line.
    lines = [t for t in r.stdout.splitlines() if t.startswith('{"cameras"')]
    if not lines:
        sys.exit(f"speed_vs_calvin: no result from calvin_speed.py:\n{r.stdout[-2000:]}")
    return json.loads(lines[-1])["mean_ms"]


def playtable_runs(args, binary, core):
    runs = []
    for _ in range(args.playtable_runs):
        r = subprocess.run(
            [
                "taskset", "-c", str(core), binary, "bench", "--render", "--steps", "800",
                "--worlds", str(args.worlds),
            ],
            capture_output=True,
            text=True,
        )
        if r.returncode != 0:
            sys.exit(f"speed_vs_calvin: playtable bench failed:\n{r.stderr[-2000:]}")
        runs.append(bench_means(r.stdout))
    return runs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calvin-env", required=True, help="checkout of mees/calvin_env at 797142c")
    ap.add_argument("--calvin-python", required=True, help="a Python with pybullet 3.2.7 and calvin_env's requirements")
    ap.add_argument(
        "--playtable", action="append",
        help="a playtable binary (default target/release/playtable); repeat to compare builds",
    )
    ap.add_argument("--rounds", type=int, default=2, help="rounds of both core orders")
    ap.add_argument("--calvin-steps", type=int, default=150)
    ap.add_argument("--playtable-runs", type=int, default=3, help="bench runs per round and core")
    ap.add_argument(
        "--worlds", type=int, default=1,
        help="playtable worlds per submission (bench --worlds): its figure is per world-step",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    for name in ("rounds", "calvin_steps", "playtable_runs", "worlds"):
        if getattr(args, name) < 1:
            sys.exit(f"speed_vs_calvin: --{name.replace('_', '-')} must be at least 1")
    binaries = list(dict.fromkeys(args.playtable or [str(ROOT / "target" / "release" / "playtable")]))
    for b in binaries:
        if not Path(b).exists():
            sys.exit(f"speed_vs_calvin: {b} not found (cargo build --release)")
    label = len(binaries) > 1

    results = []
    for r in range(args.rounds):
        # Each binary in turn first and last, so a drift within the round evens out.
        order = binaries if r % 2 == 0 else binaries[::-1]
        for core in (1, 0):
            # CALVIN, then playtable, then CALVIN again, each alone on the machine: within a
            # minute or two, so the machine's speed is about the same for both (it drifts by
            # ~10% from one minute to the next), and neither slows the other down (run at once
            # on the two cores, playtable's step takes ~20% longer: shared cache).
            # The ratio moves with the hour (docs/speed.md), so each round says when it ran.
            at = time.strftime("%Y-%m-%d %H:%M:%S %Z")
            before = calvin_run(args, core, "static_and_gripper")
            runs = {b: playtable_runs(args, b, core) for b in order}
            after = calvin_run(args, core, "static_and_gripper")
            c_cam = (before + after) / 2
            c_ctl = calvin_run(args, core, "no_cameras")
            for b in binaries:
                p_ctl = statistics.fmean(c for c, _ in runs[b])
                p_cam = statistics.fmean(s for _, s in runs[b])
                row = {
                    "round": r + 1,
                    "core": core,
                    "started": at,
                    "playtable": b,
                    "playtable_worlds": args.worlds,
                    "calvin_step_with_cameras_ms": c_cam,
                    "calvin_step_with_cameras_before_after_ms": [before, after],
                    "playtable_step_with_cameras_ms": p_cam,
                    "playtable_runs": len(runs[b]),
                    "ratio_with_cameras": c_cam / p_cam,
                    "calvin_control_step_ms": c_ctl,
                    "playtable_control_step_ms": p_ctl,
                    "ratio_control": c_ctl / p_ctl,
                }
                results.append(row)
                if not args.json:
                    name = f" ({b})" if label else ""
                    print(
                        f"round {row['round']}, core {core} ({at}): with both cameras CALVIN "
                        f"{c_cam:.1f} ms, playtable{name} {p_cam:.3f} ms (mean of {len(runs[b])} "
                        f"runs) = {row['ratio_with_cameras']:.0f}x; control step CALVIN "
                        f"{c_ctl:.2f} ms, playtable {p_ctl:.3f} ms = {row['ratio_control']:.1f}x",
                        flush=True,
                    )
    summaries = []
    for b in binaries:
        mine = [r for r in results if r["playtable"] == b]
        cam = [r["ratio_with_cameras"] for r in mine]
        ctl = [r["ratio_control"] for r in mine]
        summaries.append({
            "playtable": b,
            "ratio_with_cameras_min": min(cam),
            "ratio_with_cameras_mean": statistics.fmean(cam),
            "ratio_control_min": min(ctl),
            "ratio_control_mean": statistics.fmean(ctl),
        })
    if args.json:
        # One binary: its summary's keys at the top level, as before more than one was allowed.
        top = {k: v for k, v in summaries[0].items() if k != "playtable"} if not label else {}
        print(json.dumps({"rounds": results, **top, "binaries": summaries}, indent=1))
    else:
        for s in summaries:
            name = f" ({s['playtable']})" if label else ""
            print(
                f"step with both cameras: playtable{name} is {s['ratio_with_cameras_mean']:.0f}x "
                f"CALVIN (lowest {s['ratio_with_cameras_min']:.0f}x); control step "
                f"{s['ratio_control_mean']:.1f}x (lowest {s['ratio_control_min']:.1f}x)"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
