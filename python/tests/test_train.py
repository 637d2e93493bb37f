"""The baselines' training scripts (examples/train/) end to end at toy size: a 2-chain dataset,
a few epochs, the loss goes down, the exported model loads in playtable and gives finite
actions for every step of a chain. Needs torch and onnx, which the CI venv does not have
(PyPI's torch is ~3 GB): skipped there; `scripts/train-test.sh` runs it in a torch venv."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def toy(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("train") / "d"
    cli("dataset", "--chains", "2", "--validation", "0", "--no-depth", "--out", out)
    names = [t["name"] for t in json.loads(cli("tasks", "list", "--json").stdout)]
    (out / "tasks.json").write_text(json.dumps(names))
    return out


def train(script, dataset, out, *args):
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "train" / script), str(dataset), "--out", str(out),
                        *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    return [float(x) for x in re.findall(r"loss ([0-9.]+)", p.stdout)]


def runs_a_chain(cli, model, out):
    # The ONNX runtime fails the run on a non-finite output (tests/onnx.rs), so a finished run
    # means every action was finite. (A toy model may still drive the arm into a blow-up: the
    # chain then ends as `unstable`, which is not an error.)
    cli("eval", "--policy", f"onnx:{model}", "--chains", "1", "--record", "none", "--out", out)
    chains = [json.loads(line) for line in (out / "chains.jsonl").read_text().splitlines()]
    assert len(chains) == 1 and sum(chains[0]["steps"]) > 0, chains


def test_state_baseline_trains_and_runs(cli, toy, tmp_path):
    losses = train("train_state.py", toy, tmp_path / "m.onnx", "--epochs", 8, "--hidden", 64, "--batch", 32)
    assert len(losses) == 8 and losses[-1] < 0.7 * losses[0], losses
    runs_a_chain(cli, tmp_path / "m.onnx", tmp_path / "e")


def test_vision_baseline_trains_and_runs(cli, toy, tmp_path):
    losses = train("train_vision.py", toy, tmp_path / "m.onnx", "--epochs", 6, "--hidden", 64, "--batch", 32,
                   "--lr", 1e-3)
    assert len(losses) == 6 and losses[-1] < 0.85 * losses[0], losses
    runs_a_chain(cli, tmp_path / "m.onnx", tmp_path / "e")


def test_training_is_seeded(toy, tmp_path):
    import torch

    a = train("train_state.py", toy, tmp_path / "a.onnx", "--epochs", 2, "--hidden", 32)
    b = train("train_state.py", toy, tmp_path / "b.onnx", "--epochs", 2, "--hidden", 32)
    assert a == b
    wa = torch.load(str(tmp_path / "a.onnx") + ".ckpt", weights_only=False)["model"]
    wb = torch.load(str(tmp_path / "b.onnx") + ".ckpt", weights_only=False)["model"]
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
