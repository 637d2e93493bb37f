#!/usr/bin/env python3
"""playtable beside CALVIN, stream by stream: replays each of CALVIN's measured action streams
(tests/fixtures/calvin/, see its README) in playtable from the same reset and prints each
stream's worst difference from CALVIN's own trajectory, with the tolerances issue #16 sets.

    python3 scripts/fidelity.py [--playtable target/release/playtable] [--scene D] [--json]

`--scene` takes a scene file too: a copy of scenes/calvin_D.toml with other physics settings
shows what those settings do to the agreement with CALVIN.

Standard library only. Exit status 1 when a stream is outside its tolerance. Tolerances:
TCP within 2 mm at every step on the free-space streams (trans_x, rot_z, step_x,
random_smooth, abs); gripper width within 3 mm at every step; no joint faster than CALVIN's
cap (2 rad/s = 0.0667 rad per 30 Hz step, plus 1%); the part a stream moves within 5 mm of
CALVIN's travel at every step; the switch push ends with the bulb on, as CALVIN's does. The
block streams (the scripted expert's pushes, lifts and a rotation, scripts/block_streams.py)
hold the block's centre to the parts' 5 mm (its yaw is printed, with no tolerance); the two
pushes are outside it (docs/fidelity.md, "Blocks").
"""

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "tests" / "fixtures" / "calvin"
FREE_SPACE = {"trans_x", "rot_z", "step_x", "random_smooth", "abs"}
# The part each contact stream moves (its scene_obs index).
PART = {"drawer": 1, "door": 0, "button": 2, "switch": 3}
# The block each block stream moves (the scene_obs index of its x; x, y, z follow).
BLOCK = {"push_pink_block_left": 18, "push_red_block_right": 6, "lift_pink_block_table": 18,
         "lift_red_block_table": 6, "rotate_red_block_right": 6}
STREAMS = ["trans_x", "rot_z", "gripper", "step_x", "random_smooth", "abs",
           "drawer", "door", "button", "switch", *BLOCK]
TCP_MM, GRIP_MM, PART_MM = 2.0, 3.0, 5.0
JOINT_CAP = 2.0 / 30.0 * 1.01


def read_lines(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def compare(binary, scene, name, tmp):
    folder = FIXTURES / name
    out = Path(tmp) / f"{name}.jsonl"
    subprocess.run(
        [binary, "rollout", "--scene", scene, "--reset", str(FIXTURES / "reset_state6.json"),
         "--actions", str(folder / "actions.jsonl"), "--out", str(out)],
        check=True, capture_output=True)
    calvin = {c["step"]: c for c in read_lines(folder / "calvin.jsonl")}
    ours = read_lines(out)
    tcp = grip = joint = part = block = yaw = 0.0
    prev = calvin[-1]["robot_obs"]
    for p in ours:
        c = calvin.get(p["step"])
        if c is None:
            continue
        r, cr = p["robot_obs"], c["robot_obs"]
        tcp = max(tcp, math.dist(r[0:3], cr[0:3]) * 1000)
        grip = max(grip, abs(r[6] - cr[6]) * 1000)
        joint = max(joint, max(abs(a - b) for a, b in zip(r[7:14], prev[7:14])))
        prev = r
        if name in PART:
            j = PART[name]
            part = max(part, abs(p["scene_obs"][j] - c["scene_obs"][j]) * 1000)
        if name in BLOCK:
            b = BLOCK[name]
            block = max(block, math.dist(p["scene_obs"][b:b + 3], c["scene_obs"][b:b + 3]) * 1000)
            turn = p["scene_obs"][b + 5] - c["scene_obs"][b + 5]
            yaw = max(yaw, abs(math.degrees((turn + math.pi) % (2 * math.pi) - math.pi)))
    end, calvin_end = ours[-1]["scene_obs"], calvin[max(calvin)]["scene_obs"]
    problems = []
    if name in FREE_SPACE and tcp > TCP_MM:
        problems.append(f"TCP {tcp:.1f} mm > {TCP_MM}")
    if grip > GRIP_MM:
        problems.append(f"gripper {grip:.1f} mm > {GRIP_MM}")
    if joint > JOINT_CAP:
        problems.append(f"joint {joint:.4f} rad/step > {JOINT_CAP:.4f}")
    if name in PART and part > PART_MM:
        problems.append(f"part {part:.1f} mm > {PART_MM}")
    if name in BLOCK and block > PART_MM:
        problems.append(f"block {block:.1f} mm > {PART_MM}")
    if name == "switch" and end[4] != calvin_end[4]:
        problems.append(f"bulb {end[4]:.0f}, CALVIN {calvin_end[4]:.0f}")
    return {"stream": name, "tcp_mm": tcp, "gripper_mm": grip, "joint_rad_per_step": joint,
            "part_mm": part if name in PART else None,
            "block_mm": block if name in BLOCK else None,
            "block_yaw_deg": yaw if name in BLOCK else None, "bulb": end[4],
            "calvin_bulb": calvin_end[4], "problems": problems}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--playtable", default=str(ROOT / "target" / "release" / "playtable"))
    ap.add_argument("--scene", default="D", help="bundled scene name or scene file (default D)")
    ap.add_argument("--json", action="store_true", help="print one JSON object per stream")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [compare(args.playtable, args.scene, n, tmp) for n in STREAMS]
    if args.json:
        for r in rows:
            print(json.dumps(r))
    else:
        print(f"{'stream':23} {'TCP mm':>7} {'grip mm':>8} {'joint rad/step':>15} {'part mm':>8} "
              f"{'block mm':>9} {'yaw deg':>8}  outside tolerance")
        for r in rows:
            part = "" if r["part_mm"] is None else f"{r['part_mm']:.1f}"
            block = "" if r["block_mm"] is None else f"{r['block_mm']:.1f}"
            yaw = "" if r["block_yaw_deg"] is None else f"{r['block_yaw_deg']:.1f}"
            print(f"{r['stream']:23} {r['tcp_mm']:7.1f} {r['gripper_mm']:8.1f} "
                  f"{r['joint_rad_per_step']:15.4f} {part:>8} {block:>9} {yaw:>8}  "
                  f"{'; '.join(r['problems']) or '-'}")
    return 1 if any(r["problems"] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
