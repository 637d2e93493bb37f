#!/usr/bin/env python3
"""Where a step's work goes, in instructions: the load-independent companion of `playtable
bench`'s wall-clock stage table (issue #17).

    python3 scripts/step_instructions.py [--playtable target/release/playtable] [--scene D]
                                         [--steps 60,180] [--top 12] [--json]
                                         [--calvin [--calvin-steps 20,60]]

Runs `playtable bench` (control steps: a step, the observation vectors and a task check) and
`playtable bench --render` (those, then the same steps again, each followed by rendering both
cameras and reading them back, then the observation vectors, the stability check, a contact
snapshot and a task check: what CALVIN's `env.step()` returns, its observation and its info) under valgrind's callgrind at two step counts each, four runs
two at a time, and subtracts the short runs from the long ones, so start-up (device creation,
shader compilation, scene loading) cancels out. What is left, divided by the difference in
steps, is the cost of one control step and of one step with both cameras, per part of the
stack: rapier and its maths, playtable's own simulation code, the renderer's CPU
side (playtable_render, wgpu, glam), Mesa's driver (lavapipe or llvmpipe), the code Mesa's
LLVM compiles at run time (shaders, triangle setup: callgrind names it `???` without a
file), and libc (memcpy, malloc). Instruction counts are what to compare before and after a
change on a machine whose speed varies from hour to hour. They do not see cache misses or the
kernel (page faults), and valgrind counts each round of a `rep` string instruction, which
overstates memset and memcpy: confirm a win on the wall clock too (`playtable bench`, two
binaries side by side on pinned cores).

`--calvin` counts CALVIN's own `env.step()` with both cameras the same way (scene D, static
200x200 and gripper 84x84 through pybullet's EGL renderer on Mesa's llvmpipe, as
`scripts/calvin_speed.py` times it; two step counts, default 20,60, subtracted) and prints the
ratio of the two steps' instructions: a "times CALVIN" that, unlike `speed-vs-calvin.sh`'s
wall-clock ratio, does not move with the hour. It is not the wall-clock ratio: the two run
different code (Python, pybullet's C++, llvmpipe's GL driver) at different instructions per
cycle. It sets CALVIN up first (`scripts/calvin-setup.sh`) and takes about 15 minutes more.

Needs valgrind, and installs it through `scripts/setup.sh --profiling` when it is missing.
The defaults take about a minute on 2 cores. The long run is at most 300 steps: `bench`
resets its world every 300 steps and `bench --render` does not, so past that the two runs'
steps differ. Standard library only.
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Parts of the stack, by function name (the crate path callgrind shows) or by the object file.
# The first match wins.
PARTS = [
    ("physics (rapier, parry, nalgebra)", r"^(rapier3d|parry3d|nalgebra|simba|matrixmultiply)::|^<(rapier3d|parry3d|nalgebra)"),
    ("playtable's simulation (IK, observations, task checks)", r"playtable_sim::"),
    ("renderer, CPU side (playtable_render, wgpu, glam)", r"playtable_render::|wgpu|naga|glam::"),
    ("playtable, other", r"playtable"),
]
OBJECTS = [
    ("Mesa's driver (lavapipe / llvmpipe)", r"libvulkan_lvp|swrast_dri|libgallium"),
    ("libc (memcpy, memset, malloc)", r"libc\.so|libm\.so"),
    ("LLVM (compiling shaders)", r"libLLVM"),
]
JIT = "code compiled by Mesa at run time (shaders, setup)"

# The two runs of a count are subtracted, so each must compile the same shaders: with Mesa's
# on-disk shader cache (lavapipe has one in Mesa 25), runs started together compile different
# amounts and the difference came out 4 M instructions a step off (docs/speed.md).
NO_SHADER_CACHE = {"MESA_SHADER_CACHE_DISABLE": "true"}

LINE = re.compile(r"^\s*([\d,]+) \([^)]*\)\s+(\S.*?)(?:\s+\[(.*)\])?\s*$")


def run_callgrind(playtable, scene, steps, render, out):
    cmd = [
        "valgrind",
        "--tool=callgrind",
        "--smc-check=all",  # Mesa writes the code it then runs.
        f"--callgrind-out-file={out}",
        str(playtable),
        "bench",
        "--scene",
        scene,
        "--steps",
        str(steps),
    ]
    if render:
        cmd.append("--render")
    env = dict(os.environ)
    # As the CLI sets it: Mesa rasterizes in the calling thread.
    env.setdefault("LP_NUM_THREADS", "0")
    env.update(NO_SHADER_CACHE)
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        sys.exit(f"step_instructions: {' '.join(cmd)} failed:\n{r.stderr[-2000:]}")


def run_calvin_callgrind(python, calvin_env, steps, out):
    """CALVIN's `env.step()` with both cameras, `steps` of them after its ten untimed ones."""
    cmd = [
        "valgrind",
        "--tool=callgrind",
        "--smc-check=all",  # Mesa writes the code it then runs, here too.
        f"--callgrind-out-file={out}",
        python,
        str(ROOT / "scripts" / "calvin_speed.py"),
        "--calvin-env",
        calvin_env,
        "--cameras",
        "static_and_gripper",
        "--steps",
        str(steps),
        "--json",
    ]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(calvin_env).resolve()) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(NO_SHADER_CACHE)
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        sys.exit(f"step_instructions: {' '.join(cmd)} failed:\n{r.stderr[-2000:]}")


def total_instructions(path):
    """The whole run's instructions, every thread's, from callgrind's summary line."""
    for line in Path(path).read_text(errors="replace").splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    sys.exit(f"step_instructions: no totals in {path}")


def two_counts(text, what):
    try:
        short, long = (int(s) for s in text.split(","))
    except ValueError:
        sys.exit(f"step_instructions: {what} takes two numbers, short,long; got {text!r}")
    return short, long


def self_costs(path):
    """Exclusive instructions per (function, object) from callgrind_annotate."""
    r = subprocess.run(
        ["callgrind_annotate", "--threshold=100", str(path)],
        capture_output=True,
        text=True,
        check=True,
    )
    costs = {}
    for line in r.stdout.splitlines():
        m = LINE.match(line)
        if not m or "PROGRAM TOTALS" in line:
            continue
        name = m.group(2)
        name = name.split(":", 1)[1] if name.startswith("???:") else name
        key = (name, m.group(3) or "")
        costs[key] = costs.get(key, 0) + int(m.group(1).replace(",", ""))
    return costs


def part_of(name, obj):
    if name.startswith("0x") and obj in ("", "???"):
        return JIT
    for label, pattern in OBJECTS:
        if re.search(pattern, obj):
            return label
    for label, pattern in PARTS:
        if re.search(pattern, name):
            return label
    return "Rust std and generic code (iterators, sorting, allocation)"


def per_step(short, long, steps):
    keys = set(short) | set(long)
    return {k: (long.get(k, 0) - short.get(k, 0)) / steps for k in keys}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--playtable", default=str(ROOT / "target" / "release" / "playtable"))
    ap.add_argument("--scene", default="D")
    ap.add_argument("--steps", default="60,180", help="the two step counts, short,long")
    ap.add_argument("--top", type=int, default=12, help="functions to list")
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--calvin",
        action="store_true",
        help="count CALVIN's env.step() with both cameras too, and print the ratio (scene D)",
    )
    ap.add_argument("--calvin-steps", default="20,60", help="CALVIN's two step counts, short,long")
    a = ap.parse_args()
    if not (shutil.which("valgrind") and shutil.which("callgrind_annotate")):
        subprocess.run(["bash", str(ROOT / "scripts" / "setup.sh"), "--profiling"], check=True)
    if not (shutil.which("valgrind") and shutil.which("callgrind_annotate")):
        sys.exit("step_instructions: needs valgrind (`scripts/setup.sh --profiling` installs it)")
    playtable = Path(a.playtable)
    if not playtable.is_file():
        sys.exit(f"step_instructions: no binary at {playtable}; `cargo build --release` first")
    short, long = two_counts(a.steps, "--steps")
    if not 0 < short < long <= 300:
        sys.exit(f"step_instructions: --steps needs 0 < short < long <= 300; got {a.steps!r}")
    calvin = None
    if a.calvin:
        if a.scene != "D":
            sys.exit("step_instructions: --calvin compares scene D, CALVIN's; leave --scene out")
        c_short, c_long = two_counts(a.calvin_steps, "--calvin-steps")
        # calvin_speed.py starts its 300-action stream over past that: keep to one pass.
        if not 0 < c_short < c_long <= 290:
            sys.exit(f"step_instructions: --calvin-steps needs 0 < short < long <= 290; got {a.calvin_steps!r}")
        setup = subprocess.run(
            ["bash", str(ROOT / "scripts" / "calvin-setup.sh")],
            capture_output=True,
            text=True,
        )
        if setup.returncode != 0:
            sys.exit(f"step_instructions: scripts/calvin-setup.sh failed:\n{setup.stderr[-2000:]}")
        calvin = setup.stdout.split()[-2:]

    with tempfile.TemporaryDirectory() as tmp:
        runs = [(render, n) for render in (False, True) for n in (short, long)]
        outs = {r: Path(tmp) / f"cg.{int(r[0])}.{r[1]}" for r in runs}
        jobs = [lambda r=r: run_callgrind(playtable, a.scene, r[1], r[0], outs[r]) for r in runs]
        if calvin:
            c_outs = {n: Path(tmp) / f"cg.calvin.{n}" for n in (c_short, c_long)}
            # The long CALVIN run first: it is the longest of all.
            jobs = [
                lambda n=n: run_calvin_callgrind(calvin[0], calvin[1], n, c_outs[n])
                for n in (c_long, c_short)
            ] + jobs
        with ThreadPoolExecutor(max_workers=2) as pool:
            list(pool.map(lambda job: job(), jobs))
        costs = {r: self_costs(outs[r]) for r in runs}
        if calvin:
            c_totals = {n: total_instructions(c_outs[n]) for n in c_outs}
            calvin_step = (c_totals[c_long] - c_totals[c_short]) / (c_long - c_short)

    control = per_step(costs[(False, short)], costs[(False, long)], long - short)
    both = per_step(costs[(True, short)], costs[(True, long)], long - short)
    # `bench --render` first runs `bench`'s control steps, then the same steps again with both
    # cameras rendered after each, and the observations, stability check, contacts and task
    # check after that: the difference is one such step.
    cameras = {k: both.get(k, 0) - control.get(k, 0) for k in set(both) | set(control)}

    def by_part(costs_):
        out = {}
        for (name, obj), v in costs_.items():
            p = part_of(name, obj)
            out[p] = out.get(p, 0) + v
        return out

    parts_control, parts_cameras = by_part(control), by_part(cameras)
    labels = sorted(
        set(parts_control) | set(parts_cameras),
        key=lambda p: -(parts_control.get(p, 0) + parts_cameras.get(p, 0)),
    )
    top = sorted(cameras.items(), key=lambda kv: -kv[1])[: a.top]
    top_control = sorted(control.items(), key=lambda kv: -kv[1])[: a.top]
    if a.json:
        print(
            json.dumps(
                {
                    "scene": a.scene,
                    "steps": [short, long],
                    "control_step": parts_control,
                    "step_with_cameras": parts_cameras,
                    "top_control": [[n, o, v] for (n, o), v in top_control],
                    "top_cameras": [[n, o, v] for (n, o), v in top],
                    **(
                        {
                            "calvin_steps": [c_short, c_long],
                            "calvin_step_with_cameras": calvin_step,
                            "calvin_over_playtable": calvin_step / sum(parts_cameras.values()),
                        }
                        if calvin
                        else {}
                    ),
                },
                indent=1,
            )
        )
        return
    total_c, total_r = sum(parts_control.values()), sum(parts_cameras.values())
    print(f"scene {a.scene}: instructions per step, bench runs of {short} and {long} steps subtracted")
    print()
    print("| part | control step (bench: step, observation, task check) | step with both cameras (and observations, contacts, task check) |")
    print("|---|---|---|")
    for p in labels:
        c, r = parts_control.get(p, 0), parts_cameras.get(p, 0)
        if abs(c) < 5e3 and abs(r) < 5e3:
            continue
        print(f"| {p} | {c / 1e6:.2f} M | {r / 1e6:.2f} M |")
    print(f"| **total** | **{total_c / 1e6:.2f} M** | **{total_r / 1e6:.2f} M** |")
    for title, rows in (("control step", top_control), ("step with both cameras", top)):
        print()
        print(f"most expensive functions of the {title} (self instructions per step):")
        for (name, obj), v in rows:
            where = f"  [{Path(obj).name}]" if obj else ""
            print(f"  {v / 1e3:9.1f} K  {name[:110]}{where}")
    if calvin:
        print()
        print(
            f"CALVIN's env.step() with both cameras: {calvin_step / 1e6:.1f} M instructions a step "
            f"(calvin_speed.py runs of {c_short} and {c_long} steps subtracted), "
            f"{calvin_step / total_r:.1f}x playtable's step with both cameras"
        )


if __name__ == "__main__":
    main()
