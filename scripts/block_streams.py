#!/usr/bin/env python3
"""Make the block streams of tests/fixtures/calvin/: the scripted expert's actions for a block
task, from the fixtures' reset, replayed in CALVIN's own environment.

For each task the expert runs in playtable (`playtable rollout --policy scripted --task T`
from `reset_state6.json`) until the task is done; its executed actions (absolute Cartesian
targets), followed by the last one held for a while so the block comes to rest (pushes) or
hangs in the grip (lifts), become `actions.jsonl`. `scripts/calvin_rollout.py` then steps them
in CALVIN and the state lines become `calvin.jsonl` (only `step`, `robot_obs`, `scene_obs`, as
the other streams hold). The streams are open loop on both sides: what the fixture measures is
how each world moves the block under the same hand motion.

    PYTHONPATH=calvin_env calvin-venv/bin/python scripts/block_streams.py \\
        --calvin-env calvin_env [--playtable target/release/playtable] [--only TASK]

docs/fidelity.md says how to set up calvin_env and its Python.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "tests" / "fixtures" / "calvin"
# Each task with how many control steps its last action is held after the task is done.
STREAMS = {
    "push_pink_block_left": 20,
    "push_red_block_right": 20,
    "lift_pink_block_table": 45,
    "lift_red_block_table": 45,
    "rotate_red_block_right": 20,
}


def expert_actions(playtable, task, hold, tmp):
    out = Path(tmp) / f"{task}.expert.jsonl"
    subprocess.run(
        [playtable, "rollout", "--reset", str(FIXTURES / "reset_state6.json"),
         "--policy", "scripted", "--task", task, "--out", str(out)],
        check=True, capture_output=True)
    lines = [json.loads(line) for line in out.read_text().splitlines() if line.strip()]
    if not lines or not lines[-1]["task_done"]:
        sys.exit(f"{task}: the expert did not finish it from the fixtures' reset")
    actions = [line["action"] for line in lines]
    return actions + [actions[-1]] * hold


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calvin-env", required=True, help="checkout of mees/calvin_env at 797142c")
    ap.add_argument("--playtable", default=str(ROOT / "target" / "release" / "playtable"))
    ap.add_argument("--only", choices=sorted(STREAMS), help="make one stream only")
    args = ap.parse_args()
    tasks = [args.only] if args.only else list(STREAMS)
    with tempfile.TemporaryDirectory() as tmp:
        for task in tasks:
            folder = FIXTURES / task
            folder.mkdir(exist_ok=True)
            actions = expert_actions(args.playtable, task, STREAMS[task], tmp)
            (folder / "actions.jsonl").write_text("".join(json.dumps(a) + "\n" for a in actions))
            raw = Path(tmp) / f"{task}.calvin.jsonl"
            subprocess.run(
                [sys.executable, str(ROOT / "scripts" / "calvin_rollout.py"),
                 "--calvin-env", args.calvin_env,
                 "--reset", str(FIXTURES / "reset_state6.json"),
                 "--actions", str(folder / "actions.jsonl"), "--out", str(raw)],
                check=True, capture_output=True)
            kept = []
            for line in raw.read_text().splitlines():
                if line.strip():
                    d = json.loads(line)
                    kept.append({k: d[k] for k in ("step", "robot_obs", "scene_obs")})
            (folder / "calvin.jsonl").write_text("".join(json.dumps(d) + "\n" for d in kept))
            print(f"{task}: {len(actions)} actions, {len(kept)} CALVIN states")
    return 0


if __name__ == "__main__":
    sys.exit(main())
