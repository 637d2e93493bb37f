"""playtable.VectorEnv against Gymnasium's own SyncVectorEnv over playtable.Env (Gymnasium has no
vector-env checker; its reference vector implementation is the ruler here)."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import playtable


def actions(n, steps, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, size=(steps, n, 7)).astype(np.float32)


def same(a, b, where):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            same(a[k], b[k], f"{where}.{k}")
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
        assert np.array_equal(a, b), f"{where}: values differ"


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_matches_gymnasiums_sync_vector_env_bit_for_bit(mode):
    n, limit, steps = 3, 4, 11  # episodes end by truncation at steps 4 and 8: two autoresets
    vec = playtable.VectorEnv(n, seed=5, render=True, max_episode_steps=limit, autoreset_mode=mode)
    ref = SyncVectorEnv(
        [lambda i=i: gym.wrappers.TimeLimit(playtable.Env(seed=5 + i, render=True), limit) for i in range(n)],
        autoreset_mode=mode,
    )
    assert vec.single_observation_space == ref.single_observation_space
    assert vec.observation_space == ref.observation_space
    assert vec.action_space == ref.action_space
    a_obs, _ = vec.reset()
    b_obs, _ = ref.reset()
    same(a_obs, b_obs, "reset")
    assert vec.observation_space.contains(a_obs)
    for t, act in enumerate(actions(n, steps)):
        a = vec.step(act)
        b = ref.step(act)
        same(a[0], b[0], f"step {t} obs")
        for k, name in ((1, "reward"), (2, "terminated"), (3, "truncated")):
            assert np.array_equal(a[k], b[k]), f"step {t} {name}: {a[k]} vs {b[k]}"
        if mode == AutoresetMode.SAME_STEP and b[3].any():
            for i in np.flatnonzero(b[3]):
                same(a[4]["final_obs"][i], b[4]["final_obs"][i], f"step {t} final_obs {i}")
            assert np.array_equal(a[4]["_final_obs"], b[4]["_final_obs"])
    # A seeded reset gives world i the layout seed + i, as Gymnasium seeds its sub-envs.
    same(vec.reset(seed=9)[0], ref.reset(seed=9)[0], "seeded reset")
    ref.close()


def test_threads_do_not_change_anything():
    runs = []
    for threads in (1, 3):
        vec = playtable.VectorEnv(4, seed=1, render=False, max_episode_steps=6, threads=threads)
        obs, _ = vec.reset()
        trace = [np.concatenate([obs["robot_obs"], obs["scene_obs"]], axis=1)]
        for act in actions(4, 9, seed=3):
            obs, *_ = vec.step(act)
            trace.append(np.concatenate([obs["robot_obs"], obs["scene_obs"]], axis=1))
        runs.append(np.stack(trace))
    assert runs[0].tobytes() == runs[1].tobytes()


def test_disabled_autoreset_asks_for_a_reset_and_reset_mask_resets_only_those():
    vec = playtable.VectorEnv(2, render=False, max_episode_steps=2, autoreset_mode="disabled")
    vec.reset(seed=0)
    zero = np.zeros((2, 7), dtype=np.float32)
    vec.step(zero)
    _, _, _, truncated, _ = vec.step(zero)
    assert truncated.tolist() == [True, True]
    with pytest.raises(RuntimeError, match="reset_mask"):
        vec.step(zero)
    before = vec._vec.scene_obs().copy()
    obs, _ = vec.reset(seed=[None, 7], options={"reset_mask": np.array([False, True])})
    assert np.array_equal(obs["scene_obs"][0], before[0])  # world 0 untouched
    fresh = playtable.Env(render=False)
    assert np.array_equal(obs["scene_obs"][1], fresh.reset(seed=7)[0]["scene_obs"])
    with pytest.raises(RuntimeError, match=r"worlds \[0\]"):
        vec.step(zero)


def test_bad_input_is_refused_with_what_was_expected():
    vec = playtable.VectorEnv(2, render=False)
    vec.reset()
    with pytest.raises(ValueError, match=r"expected shape \(2, 7\)"):
        vec.step(np.zeros((3, 7)))
    with pytest.raises(ValueError, match="unknown task"):
        vec.set_task("fly")
    with pytest.raises(ValueError, match="one name or 2"):
        vec.set_task(["open_drawer"])
    with pytest.raises(ValueError, match="unknown keys"):
        vec.reset(options={"state": {}})
    with pytest.raises(ValueError, match="at least 1"):
        playtable.VectorEnv(0, render=False)
    with pytest.raises(ValueError, match="autoreset_mode: expected one of next_step"):
        playtable.VectorEnv(1, render=False, autoreset_mode="sometimes")


def test_a_done_task_rewards_terminates_and_autoresets_as_gymnasium_does(cli, tmp_path):
    # The scripted expert's open_drawer actions from layout 0 (the CLI says when the check
    # passes) drive world 0; world 1 holds still.
    log = tmp_path / "expert.jsonl"
    cli("rollout", "--scene", "D", "--seed", "0", "--policy", "scripted-rel", "--task", "open_drawer", "--out", log)
    lines = [json.loads(l) for l in log.read_text().splitlines()]
    assert lines[-1]["task_done"] and not any(l["task_done"] for l in lines[:-1])
    expert = [l["action"]["action"] for l in lines] + [[0.0] * 7]  # one more: the autoreset step
    kw = dict(render=False, task="open_drawer", max_episode_steps=360)
    vec = playtable.VectorEnv(2, seed=0, **kw)
    ref = SyncVectorEnv([lambda i=i: gym.wrappers.TimeLimit(playtable.Env(seed=i, render=False, task="open_drawer"), 360) for i in range(2)])
    same(vec.reset()[0], ref.reset()[0], "reset")
    for t, a in enumerate(expert):
        act = np.array([a, [0.0] * 7], dtype=np.float32)
        obs, reward, terminated, truncated, info = vec.step(act)
        b = ref.step(act)
        same(obs, b[0], f"step {t}")
        assert np.array_equal(reward, b[1]) and np.array_equal(terminated, b[2]), f"step {t}"
        want = 1.0 if t == len(lines) - 1 else 0.0
        assert reward.tolist() == [want, 0.0], f"step {t}: {reward}"
        if want:
            assert "open_drawer" in info["completed"][0]
    ref.close()
