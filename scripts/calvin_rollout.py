#!/usr/bin/env python3
"""Run one action file through CALVIN's own environment, for a side-by-side with playtable.

Writes one JSON line per control step as `tests/fixtures/calvin/*/calvin.jsonl` does (`step` -1
is the state after the reset), plus what CALVIN's IK asked for on that step (`ik`: the joint
solution of `calculateInverseKinematics`) and the arm joints after the step (`q`), so the IK
and the servo can be compared separately.

Needs a checkout of mees/calvin_env at 797142c and a Python with pybullet 3.2.7 and calvin_env's
requirements (numpy, hydra-core, omegaconf, gitpython, gym, numpy-quaternion, scipy,
opencv-python-headless, matplotlib, hydra-colorlog); docs/fidelity.md says how. Example:

    PYTHONPATH=calvin_env python3 scripts/calvin_rollout.py --calvin-env calvin_env \\
        --reset tests/fixtures/calvin/reset_state6.json \\
        --actions tests/fixtures/calvin/step_x/actions.jsonl --out /tmp/calvin_step_x.jsonl
"""

import argparse
import json
import os
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calvin-env", required=True, help="checkout of mees/calvin_env")
    ap.add_argument("--reset", required=True, help='{"robot_obs": [...15], "scene_obs": [...24]}')
    ap.add_argument("--actions", required=True, help="playtable's action-file format")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()

    import hydra
    import numpy as np
    import pybullet as p
    from hydra import compose, initialize_config_dir

    conf = os.path.abspath(os.path.join(args.calvin_env, "conf"))
    data = os.path.abspath(os.path.join(args.calvin_env, "data"))
    with initialize_config_dir(config_dir=conf, version_base=None):
        cfg = compose(
            config_name="config_data_collection",
            overrides=["cameras=no_cameras", "use_vr=false", f"data_path={data}"],
        )
    env = hydra.utils.instantiate(
        cfg.env, show_gui=False, use_vr=False, use_scene_info=True, use_egl=False
    )
    with open(args.reset) as fh:
        reset = json.load(fh)
    obs = env.reset(robot_obs=np.array(reset["robot_obs"]), scene_obs=np.array(reset["scene_obs"]))
    robot = env.robot

    # Keep what the IK answered on each step (CALVIN calls it once per Cartesian action).
    asked = {}
    solve = robot.mixed_ik.get_ik

    def get_ik(position, orientation):
        q = solve(position, orientation)
        asked["ik"] = [float(v) for v in q]
        return q

    robot.mixed_ik.get_ik = get_ik

    def joints():
        states = p.getJointStates(robot.robot_uid, range(7), physicsClientId=env.cid)
        return [float(s[0]) for s in states]

    def line(step, o):
        return {
            "step": step,
            "robot_obs": [float(v) for v in o["robot_obs"]],
            "scene_obs": [float(v) for v in o["scene_obs"]],
            "ik": asked.pop("ik", None),
            "q": joints(),
        }

    with open(args.actions) as fh, open(args.out, "w") as out:
        out.write(json.dumps(line(-1, obs)) + "\n")
        for k, text in enumerate(fh):
            if not text.strip():
                continue
            a = json.loads(text)
            if isinstance(a, dict):
                a = {"type": a["type"], "action": a["action"]}
            obs, _, _, _ = env.step(a)
            out.write(json.dumps(line(k, obs)) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
