import json
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import playtable

DEMO = Path(__file__).resolve().parents[2] / "examples" / "actions" / "demo.jsonl"


def test_check_env_passes():
    env = playtable.Env(scene="D", seed=0, render=True)
    check_env(env, skip_render_check=True)


def test_observations_are_calvin_shaped():
    env = playtable.Env(scene="D", render=True)
    obs, info = env.reset(seed=3)
    assert obs["rgb_obs"]["rgb_static"].shape == (200, 200, 3)
    assert obs["rgb_obs"]["rgb_static"].dtype == np.uint8
    assert obs["rgb_obs"]["rgb_gripper"].shape == (84, 84, 3)
    assert obs["depth_obs"]["depth_static"].dtype == np.float32
    assert obs["depth_obs"]["depth_gripper"].shape == (84, 84)
    assert obs["robot_obs"].shape == (15,) and obs["scene_obs"].shape == (24,)
    assert info["completed"] == [] and "robot_contacts" in info["snapshot"]


def test_observations_match_the_cli_bit_for_bit(cli, tmp_path):
    log = tmp_path / "rollout.jsonl"
    cli("rollout", "--scene", "D", "--seed", "0", "--actions", DEMO, "--out", log)
    expected = [json.loads(l) for l in log.read_text().splitlines()]
    env = playtable.Env(scene="D", render=False)
    env.reset(seed=0)
    for line, want in zip(DEMO.read_text().splitlines(), expected):
        a = json.loads(line)
        obs, *_ = env.step(a if isinstance(a, dict) else np.asarray(a, dtype=np.float32))
        assert obs["robot_obs"].tolist() == np.asarray(want["robot_obs"], dtype=np.float32).tolist()
        assert obs["scene_obs"].tolist() == np.asarray(want["scene_obs"], dtype=np.float32).tolist()


def test_reset_from_state_and_reward(cli):
    env = playtable.Env(scene="D", render=False)
    state = {"led": 0, "lightbulb": 0, "slider": "right", "drawer": "closed", "red_block": "table",
             "blue_block": "table", "pink_block": "slider_left", "grasped": 0}
    obs, info = env.reset(options={"state": state, "task": "turn_on_led"})
    assert obs["scene_obs"][4] == 0.0  # LED off
    _, reward, terminated, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert reward == 0.0 and not terminated and info["task"] == "turn_on_led"
    with pytest.raises(ValueError, match="unknown task"):
        env.set_task("fly")
    with pytest.raises(ValueError, match="missing"):
        env.reset(options={"state": {"led": 1}})
    with pytest.raises(ValueError, match="expects 7 numbers"):
        env.step([0.0, 0.0])


def test_task_helpers_mirror_the_cli(cli, tmp_path):
    names = [t["name"] for t in playtable.tasks()]
    assert len(names) == 34 and "open_drawer" in names
    assert playtable.instructions("open_drawer")[0] == json.loads(cli("tasks", "list", "--json").stdout)[names.index("open_drawer")]["instruction"]
    env = playtable.Env(render=False)
    obs, _ = env.reset(seed=1)
    start = {"robot_obs": obs["robot_obs"].tolist(), "scene_obs": obs["scene_obs"].tolist()}
    end = dict(start, scene_obs=list(start["scene_obs"]))
    end["scene_obs"][1] = 0.2  # drawer open
    (tmp_path / "s.json").write_text(json.dumps(start))
    (tmp_path / "e.json").write_text(json.dumps(end))
    want = json.loads(cli("tasks", "explain", "--start", tmp_path / "s.json", "--end", tmp_path / "e.json", "--json").stdout)
    got = playtable.explain(start, end)
    assert got == want and "open_drawer" in got["completed"]
