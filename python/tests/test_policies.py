"""Policies by name (built in, ONNX, remote) and action chunks, from Python."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import playtable

ROOT = pathlib.Path(__file__).resolve().parents[2]
MLP = ROOT / "tests" / "fixtures" / "onnx" / "mlp.onnx"


def test_a_policy_name_runs_in_rust():
    r = playtable.evaluate("noop", chains=2, record="none")
    assert r["chains"] == 2 and r["avg_len"] == 0.0
    with pytest.raises(RuntimeError, match="unknown policy `nope`"):
        playtable.evaluate("nope", chains=1)


def test_an_onnx_model_evaluates_deterministically(tmp_path):
    spec = f"onnx:{MLP}"
    a = playtable.evaluate(spec, chains=2, jobs=2, out=str(tmp_path / "a"), record="none")
    b = playtable.evaluate(spec, chains=2, jobs=1, out=str(tmp_path / "b"), record="none")
    assert a["policy"] == spec
    assert (tmp_path / "a" / "chains.jsonl").read_bytes() == (tmp_path / "b" / "chains.jsonl").read_bytes()
    assert a["policy_time"]["calls"] > 0


class Chunks:
    """Returns a [3, 7] chunk each call."""

    needs_images = False

    def __init__(self):
        self.calls = 0

    def reset(self):
        pass

    def step(self, obs, instruction):
        self.calls += 1
        a = np.zeros((3, 7), dtype=np.float32)
        a[:, 0] = 0.02
        a[:, 6] = 1.0
        return a


def test_a_python_policy_may_return_a_chunk(tmp_path):
    r = playtable.evaluate(Chunks(), chains=1, record="none", out=str(tmp_path / "run"))
    chain = json.loads((tmp_path / "run" / "chains.jsonl").read_text().splitlines()[0])
    # Each subtask starts a fresh chunk of 3: a call every third step.
    assert r["policy_time"]["calls"] == sum(-(-s // 3) for s in chain["steps"])
    assert r["simulator_time"]["calls"] == sum(chain["steps"])


def test_an_empty_chunk_is_an_error():
    class Empty(Chunks):
        def step(self, obs, instruction):
            return []

    with pytest.raises(RuntimeError, match="empty chunk"):
        playtable.evaluate(Empty(), chains=1, record="none")


@pytest.fixture
def server(tmp_path):
    """examples/policy_server.py on a free port, logging to tmp_path/log.jsonl."""
    pytest.importorskip("openpi_client")
    pytest.importorskip("websockets")
    log = tmp_path / "log.jsonl"
    p = subprocess.Popen(
        [sys.executable, str(ROOT / "examples" / "policy_server.py"), "--port", "0", "--chunk", "4", "--log", str(log)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = p.stdout.readline()
        assert line.startswith("serving on ws://"), line
        yield line.split()[-1], log
    finally:
        p.terminate()
        p.wait(timeout=10)


def test_the_example_server_drives_an_evaluation(server, tmp_path):
    url, log = server
    r = playtable.evaluate(f"{url},send=rgb_static+robot_obs+prompt", chains=1, out=str(tmp_path / "run"), record="none")
    lines = [json.loads(l) for l in log.read_text().splitlines()]
    chain = json.loads((tmp_path / "run" / "chains.jsonl").read_text().splitlines()[0])
    # A request per chunk of 4; each subtask starts a fresh chunk.
    assert r["policy_time"]["calls"] == len(lines) == sum(-(-s // 4) for s in chain["steps"])
    first = lines[0]
    # openpi-client's msgpack_numpy decoded what playtable sent.
    assert first["obs"]["rgb_static"] == {"dtype": "|u1", "shape": [200, 200, 3]}
    assert first["obs"]["robot_obs"] == {"dtype": "<f4", "shape": [15]}
    assert first["prompt"] == chain["instructions"][0]


def test_the_actions_the_server_sent_are_the_ones_executed(server, cli, tmp_path):
    url, log = server
    out = tmp_path / "rollout.jsonl"
    cli("rollout", "--policy", f"{url},send=robot_obs+prompt", "--task", "open_drawer", "--steps", "40", "--out", out)
    steps = [json.loads(l) for l in out.read_text().splitlines()]
    sent = [a for l in log.read_text().splitlines() for a in json.loads(l)["actions"]]
    assert len(steps) == 40
    for s in steps:
        assert s["action"]["type"] == "cartesian_rel"
        np.testing.assert_array_equal(np.float32(s["action"]["action"]), np.float32(sent[s["step"]]))
