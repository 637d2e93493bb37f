import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import playtable


class Hold:
    """Holds still: CALVIN's interface, no images."""

    needs_images = False

    def reset(self):
        pass

    def step(self, obs, instruction):
        return [0, 0, 0, 0, 0, 0, 1]


class Wiggle:
    """Moves with the robot state and the instruction: deterministic but not trivial."""

    needs_images = True

    def __init__(self):
        self.t = 0

    def reset(self):
        self.t = 0

    def step(self, obs, instruction):
        self.t += 1
        assert obs["rgb_obs"]["rgb_static"].shape == (200, 200, 3)
        z = float(obs["robot_obs"][2])
        k = len(instruction) % 3
        return np.array([np.sin(self.t / 9 + k), np.cos(self.t / 7), 0.5 - z, 0, 0, 0.2, 1 if self.t % 60 < 30 else -1], dtype=np.float32)


def test_evaluate_equals_the_cli(cli, tmp_path):
    cli("eval", "--policy", "noop", "--chains", "3", "--record", "none", "--out", tmp_path / "cli")
    r = playtable.evaluate(Hold(), chains=3, record="none", out=str(tmp_path / "py"), policy_name="noop")
    want = json.loads((tmp_path / "cli" / "results.json").read_text())
    for k in ["success_rate", "avg_len", "chains", "per_task", "steps", "scene_hash", "seed"]:
        assert r[k] == want[k], k
    # Chain by chain, failure reasons included: the same physics under the same actions.
    assert (tmp_path / "py" / "chains.jsonl").read_bytes() == (tmp_path / "cli" / "chains.jsonl").read_bytes()


def test_evaluate_is_deterministic_in_one_process():
    a = playtable.evaluate(Wiggle(), chains=2, record="none")
    b = playtable.evaluate(Wiggle, chains=2, jobs=2, record="none")
    for k in ["success_rate", "avg_len", "per_task", "steps"]:
        assert a[k] == b[k], k


def test_a_policy_exception_names_chain_subtask_and_step():
    class Broken(Hold):
        def __init__(self):
            self.n = 0

        def step(self, obs, instruction):
            self.n += 1
            if self.n == 5:
                raise ValueError("model exploded")
            return super().step(obs, instruction)

    with pytest.raises(RuntimeError, match=r"chain 0: subtask 1 \(rotate_blue_block_right\), step 4: policy.step raised ValueError\('model exploded'\)") as e:
        playtable.evaluate(Broken(), chains=2, record="none")
    assert isinstance(e.value.__cause__, ValueError)
    with pytest.raises(ValueError, match="jobs > 1"):
        playtable.evaluate(Hold(), chains=2, jobs=2)


def test_ctrl_c_stops_cleanly_and_keeps_finished_chains(tmp_path):
    out = tmp_path / "run"
    script = textwrap.dedent(f"""
        import signal, sys, time
        signal.signal(signal.SIGINT, signal.default_int_handler)
        import playtable

        class Slow:
            needs_images = False
            def __init__(self):
                self.steps = 0
            def step(self, obs, instruction):
                self.steps += 1
                if self.steps == 900:
                    print("READY", flush=True)
                return [0, 0, 0, 0, 0, 0, 1]

        try:
            playtable.evaluate(Slow(), chains=50, record="none", out={str(out)!r})
        except KeyboardInterrupt as e:
            print("INTERRUPTED", getattr(e, "__notes__", []), flush=True)
            sys.exit(7)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "READY"
    p.send_signal(signal.SIGINT)
    rest = p.stdout.read()
    assert p.wait(timeout=60) == 7, rest
    assert "finished chains are in" in rest
    done = (out / "chains.progress.jsonl").read_text().splitlines()
    assert len(done) >= 2, "900 steps cover two 360-step chains"
    assert all(json.loads(l)["completed"] == 0 for l in done)
    assert not (out / "results.json").exists()


def test_shards_merged_are_the_unsharded_run(tmp_path):
    # What examples/ray_eval.py does on a cluster (scripts/ray-test.sh runs it on Ray), here in
    # one process: three shards, merged, equal the run without shards byte for byte.
    whole = playtable.evaluate("scripted", chains=6, record="none", out=str(tmp_path / "whole"))
    dirs = []
    for i in range(3):
        part = playtable.evaluate("scripted", chains=6, record="none", out=str(tmp_path / f"shard-{i}"), shard=(i, 3))
        assert part["shard"] is not None and part["chains"] == 2
        dirs.append(tmp_path / f"shard-{i}")
    merged = playtable.merge(dirs, str(tmp_path / "all"))
    assert merged["avg_len"] == whole["avg_len"] and merged["per_task"] == whole["per_task"]
    assert (tmp_path / "all" / "chains.jsonl").read_bytes() == (tmp_path / "whole" / "chains.jsonl").read_bytes()
    with pytest.raises(ValueError, match="not finished|incomplete|missing|shard"):
        playtable.merge(dirs[:2], str(tmp_path / "partial"))
    with pytest.raises(ValueError, match=r"shard=\(3, 3\): expected"):
        playtable.evaluate("scripted", chains=6, shard=(3, 3))
