"""`playtable dataset --format calvin` read back with numpy alone: CALVIN's keys, shapes,
dtypes and ranges; consistent index files; statistics from the data; language windows
inside play segments and labelled with the task's variants; embeddings added."""

from pathlib import Path

import numpy as np
import pytest

import playtable
from playtable.datasets import embed, load_annotations

FRAME_KEYS = {
    "actions": ((7,), np.float32),
    "rel_actions": ((7,), np.float32),
    "robot_obs": ((15,), np.float32),
    "scene_obs": ((24,), np.float32),
    "rgb_static": ((200, 200, 3), np.uint8),
    "rgb_gripper": ((84, 84, 3), np.uint8),
    "depth_static": ((200, 200), np.float32),
    "depth_gripper": ((84, 84), np.float32),
}


@pytest.fixture(scope="module")
def dataset(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("dataset") / "d"
    cli("dataset", "--chains", "3", "--validation", "1", "--out", out, "--jobs", "2")
    return out


def frames(split: Path):
    return sorted(split.glob("episode_*.npz"))


def test_frames_have_calvins_keys_shapes_dtypes_and_ranges(dataset):
    for split in ("training", "validation"):
        files = frames(dataset / split)
        assert files, split
        # Consecutive 7-digit numbers from 0, as DiskDataset's naming lookup expects.
        assert [f.name for f in files] == [f"episode_{i:07d}.npz" for i in range(len(files))]
        for f in files[:: max(1, len(files) // 7)]:
            with np.load(f) as d:
                assert set(d.files) == set(FRAME_KEYS), f
                for key, (shape, dtype) in FRAME_KEYS.items():
                    assert d[key].shape == shape and d[key].dtype == dtype, (f, key, d[key].shape, d[key].dtype)
                assert np.all(np.abs(d["rel_actions"]) <= 1.0)
                assert d["rel_actions"][6] in (-1.0, 1.0) and d["actions"][6] == d["rel_actions"][6]
                assert d["robot_obs"][14] in (-1.0, 1.0)
                # Depth in metres: the static camera looks at the desk from about 1-7 m away,
                # the gripper camera sees the fingers from a few cm.
                assert 0.01 < d["depth_static"].min() and d["depth_static"].max() < 20
                assert 0.0 < d["depth_gripper"].min() and d["depth_gripper"].max() < 20
                assert d["rgb_static"].std() > 10  # an image, not a blank


def test_index_files_match_the_frames(dataset):
    for split in ("training", "validation"):
        d = dataset / split
        ids = np.load(d / "ep_start_end_ids.npy")
        assert ids.dtype == np.int64 and ids.ndim == 2 and ids.shape[1] == 2
        n = len(frames(d))
        # Play segments tile the frames in order.
        assert ids[0, 0] == 0 and ids[-1, 1] == n - 1
        assert np.all(ids[1:, 0] == ids[:-1, 1] + 1)
        info = np.load(d / "scene_info.npy", allow_pickle=True).item()
        assert info == {"calvin_scene_D": [0, n - 1]}
        # Within a segment, `actions` is the next frame's measured pose.
        a, b = ids[0, 0], ids[0, 0] + 1
        with np.load(d / f"episode_{a:07d}.npz") as fa, np.load(d / f"episode_{b:07d}.npz") as fb:
            assert np.array_equal(fa["actions"][:6], fb["robot_obs"][:6])


def test_statistics_are_those_of_the_data(dataset):
    import re

    d = dataset / "training"
    robot = np.stack([np.load(f)["robot_obs"] for f in frames(d)]).astype(np.float64)
    rel = np.stack([np.load(f)["rel_actions"] for f in frames(d)])
    text = (d / "statistics.yaml").read_text()
    lists = re.findall(r"(mean|std|act_min_bound|act_max_bound): \[([^\]]*)\]", text)
    values = {}
    for key, body in lists:
        values.setdefault(key, []).append(np.array([float(x) for x in body.split(",")]))
    assert "calvin_models.calvin_agent.utils.transforms.NormalizeVector" in text
    np.testing.assert_allclose(values["mean"][0], robot.mean(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(values["std"][0], robot.std(0), rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(values["act_min_bound"][0].astype(np.float32), rel.min(0))
    np.testing.assert_array_equal(values["act_max_bound"][0].astype(np.float32), rel.max(0))


def test_language_windows_lie_in_play_and_use_training_variants(dataset):
    variants = {t["name"]: t["variants"] for t in playtable.tasks()}
    for split in ("training", "validation"):
        d = dataset / split
        ann = load_annotations(d)
        ids = np.load(d / "ep_start_end_ids.npy")
        indx, texts, names = ann["info"]["indx"], ann["language"]["ann"], ann["language"]["task"]
        assert len(indx) == len(texts) == len(names) > 0
        assert "emb" not in ann["language"]
        for (start, end), text, task in zip(indx, texts, names):
            assert any(s <= start < end <= e for s, e in ids), (start, end)
            assert text in variants[task], (text, task)
        # Each finished subtask is labelled once: 5 per chain for the expert, which finishes all.
        report = playtable_report(dataset)
        assert report["splits"][split]["windows"] == len(indx)


def linked_copy(src, dst):
    """A copy whose files are hard links: playtable never rewrites a file in place (it writes
    a new one and renames it), so the shared dataset stays as it was, and copies cost no disk."""
    import os
    import shutil

    shutil.copytree(src, dst, copy_function=os.link)


def playtable_report(dataset):
    import json

    return json.loads((dataset / "dataset.json").read_text())


def test_embed_adds_vectors_in_calvins_shape(dataset, tmp_path):

    copy = tmp_path / "d"
    linked_copy(dataset, copy)

    def encode(sentences):
        # A stand-in for a sentence model: a deterministic vector per sentence.
        return np.stack([np.frombuffer(s.encode().ljust(8, b"_")[:8], dtype=np.uint8).astype(np.float32) for s in sentences])

    embed(copy, encode=encode)
    ann = load_annotations(copy / "training")
    emb = ann["language"]["emb"]
    assert emb.shape == (len(ann["language"]["ann"]), 1, 8) and emb.dtype == np.float32
    np.testing.assert_array_equal(emb[0, 0], encode([ann["language"]["ann"][0]])[0])
    evals = np.load(copy / "validation" / "lang_annotations" / "embeddings.npy", allow_pickle=True).item()
    assert len(evals) == 34 and evals["open_drawer"]["emb"].shape == (1, 1, 8)
    assert evals["open_drawer"]["ann"] == [t["instruction"] for t in playtable.tasks() if t["name"] == "open_drawer"]


def test_lang_embeddings_file_rerun_in_the_same_folder(cli, dataset, tmp_path):
    import json
    import subprocess

    copy = tmp_path / "d"
    linked_copy(dataset, copy)
    before = {p.name: p.stat().st_mtime_ns for p in frames(copy / "training")}
    table = playtable.tasks()
    sentences = sorted({s for t in table for s in [t["instruction"], *t["variants"]]})
    vectors = {s: [float(len(s)), float(i), 0.5] for i, s in enumerate(sentences)}
    emb_file = tmp_path / "emb.json"
    emb_file.write_text(json.dumps(vectors))
    # The same command plus embeddings: the chains are done, only the index files are written.
    cli("dataset", "--chains", "3", "--validation", "1", "--out", copy, "--jobs", "2", "--lang-embeddings", emb_file)
    assert before == {p.name: p.stat().st_mtime_ns for p in frames(copy / "training")}
    ann = load_annotations(copy / "training")
    for text, v in zip(ann["language"]["ann"], ann["language"]["emb"]):
        assert v.shape == (1, 3) and list(v[0]) == vectors[text]
    # A file missing a sentence is an error naming the file and the sentence.
    missing = dict(vectors)
    del missing[ann["language"]["ann"][0]]
    emb_file.write_text(json.dumps(missing))
    r = subprocess.run(
        [cli.binary, "dataset", "--chains", "3", "--validation", "1", "--out", str(copy), "--lang-embeddings", str(emb_file)],
        capture_output=True,
        text=True,
    )
    assert r.returncode != 0
    assert str(emb_file) in r.stderr and ann["language"]["ann"][0] in r.stderr, r.stderr


def test_lerobot_format_without_lerobot_says_what_to_install(cli, dataset, tmp_path):
    import importlib.util
    import subprocess
    import sys

    if importlib.util.find_spec("lerobot") is not None:
        pytest.skip("lerobot is installed here: scripts/lerobot-test.sh checks the conversion")
    copy = tmp_path / "d"
    linked_copy(dataset, copy)
    r = subprocess.run(
        [cli.binary, "dataset", "--format", "lerobot", "--chains", "3", "--validation", "1", "--out", str(copy)],
        capture_output=True,
        text=True,
        env={**__import__("os").environ, "PLAYTABLE_PYTHON": sys.executable},
    )
    assert r.returncode != 0
    assert "pip install lerobot" in r.stderr, r.stderr
    # The CALVIN-format dataset is untouched and no partial LeRobot folder is left.
    assert not (copy / "lerobot").exists() and not (copy / ".lerobot.partial").exists()
    assert len(list((copy / "training").glob("episode_*.npz"))) == len(list((dataset / "training").glob("episode_*.npz")))


def test_state_only_frames(cli, tmp_path):
    out = tmp_path / "s"
    cli("dataset", "--chains", "1", "--validation", "0", "--no-images", "--out", out)
    files = frames(out / "training")
    assert len(files) > 50
    with np.load(files[0]) as d:
        assert set(d.files) == {"actions", "rel_actions", "robot_obs", "scene_obs"}
    assert "images false" in (out / "run.json").read_text()
