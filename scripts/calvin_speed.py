#!/usr/bin/env python3
"""Time CALVIN's own `env.step()` with and without its two cameras, for a speed ratio measured
beside playtable on the same machine at the same time (issue #17's "100x CALVIN").

    PYTHONPATH=target/calvin_env target/calvin-venv/bin/python scripts/calvin_speed.py \\
        --calvin-env target/calvin_env \\
        [--cameras static_and_gripper|no_cameras] [--renderer egl|tiny] [--steps 200] [--json]

Builds scene D as CALVIN's data collection does (`conf/config_data_collection.yaml`), resets
from `tests/fixtures/calvin/reset_state6.json` and steps `random_smooth`'s actions (relative
TCP moves with the gripper open, CALVIN's 30 Hz control step of eight 1/240 s physics steps),
timing each `env.step()` call: physics, the observation and, with cameras, both renders
(static 200x200, gripper 84x84, RGB + depth), as a policy in CALVIN's evaluation loop pays for
them. The first ten steps are not timed (pybullet builds its renderer's caches then).

`--renderer egl` loads pybullet's EGL plugin as CALVIN does with `use_egl` (on a machine
without a GPU, Mesa's llvmpipe renders it); `tiny` is pybullet's own CPU rasterizer.
`scripts/speed-vs-calvin.sh` runs this and `playtable bench --render` on the same pinned
core, one after the other, and prints the ratio. `scripts/calvin-setup.sh` makes the Python
and the checkout this needs (as `scripts/calvin_rollout.py` does).
"""

import argparse
import json
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SKIP = 10


def build_env(calvin_env, cameras, renderer):
    import hydra
    from hydra import compose, initialize_config_dir

    conf = os.path.abspath(os.path.join(calvin_env, "conf"))
    data = os.path.abspath(os.path.join(calvin_env, "data"))
    with initialize_config_dir(config_dir=conf, version_base=None):
        cfg = compose(
            config_name="config_data_collection",
            overrides=[f"cameras={cameras}", "use_vr=false", f"data_path={data}"],
        )
    return hydra.utils.instantiate(
        cfg.env,
        show_gui=False,
        use_vr=False,
        use_scene_info=True,
        use_egl=(renderer == "egl"),
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calvin-env", required=True, help="checkout of mees/calvin_env at 797142c")
    ap.add_argument("--cameras", default="static_and_gripper", choices=["static_and_gripper", "no_cameras"])
    ap.add_argument("--renderer", default="egl", choices=["egl", "tiny"])
    ap.add_argument("--steps", type=int, default=200, help="timed steps (after 10 untimed)")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of a line")
    args = ap.parse_args()
    if args.steps < 1:
        sys.exit("calvin_speed: --steps must be at least 1")
    wanted = os.path.join(args.calvin_env, "conf", "config_data_collection.yaml")
    if not os.path.isfile(wanted):
        sys.exit(f"calvin_speed: {wanted} not found: --calvin-env must be a mees/calvin_env checkout")

    import numpy as np

    fixtures = os.path.join(ROOT, "tests", "fixtures", "calvin")
    with open(os.path.join(fixtures, "reset_state6.json")) as fh:
        reset = json.load(fh)
    with open(os.path.join(fixtures, "random_smooth", "actions.jsonl")) as fh:
        actions = [json.loads(t) for t in fh if t.strip()]

    env = build_env(args.calvin_env, args.cameras, args.renderer)
    def reset_env():
        env.reset(robot_obs=np.array(reset["robot_obs"]), scene_obs=np.array(reset["scene_obs"]))

    reset_env()
    times = []
    k = 0
    while len(times) < args.steps:
        if k == len(actions):
            # The stream is 300 steps; start over from the same state rather than drift away.
            reset_env()
            k = 0
        a = actions[k]
        if isinstance(a, dict):
            a = {"type": a["type"], "action": a["action"]}
        t0 = time.perf_counter()
        obs, _, _, _ = env.step(a)
        dt = time.perf_counter() - t0
        if k >= SKIP:
            times.append(dt * 1e3)
        k += 1
    if args.cameras != "no_cameras":
        rgb = obs["rgb_obs"]
        shapes = {name: list(img.shape) for name, img in rgb.items()}
    else:
        shapes = {}
    out = {
        "cameras": args.cameras,
        "renderer": args.renderer if args.cameras != "no_cameras" else None,
        "steps": len(times),
        "mean_ms": statistics.fmean(times),
        "median_ms": statistics.median(times),
        "images": shapes,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"CALVIN env.step ({args.cameras}, {out['renderer']}): mean {out['mean_ms']:.2f} ms, "
            f"median {out['median_ms']:.2f} ms over {out['steps']} steps, images {shapes}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
