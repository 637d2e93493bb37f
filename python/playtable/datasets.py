"""Reading and completing datasets written by ``playtable dataset``.

``playtable dataset --format calvin`` writes CALVIN's layout (docs/datasets.md). Its language
windows carry ``ann`` and ``task``; ``language.emb`` needs a sentence-embedding model, which
playtable does not ship. :func:`embed` adds it with a model of your choice::

    python -m playtable.datasets embed DIR [--model all-MiniLM-L6-v2]

or from Python with any encoder (a function from a list of sentences to an array ``[N, D]``)::

    from playtable.datasets import embed
    embed("DIR", encode=my_model.encode)
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from . import tasks

__all__ = ["load_annotations", "embed", "subtasks", "to_lerobot", "SPLITS"]

#: CALVIN's robot_obs and scene_obs entries (spec 3.1-3.2), as feature names.
ROBOT_OBS_NAMES = [
    "tcp_x", "tcp_y", "tcp_z", "tcp_rx", "tcp_ry", "tcp_rz", "gripper_width",
    "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_7", "gripper_action",
]
SCENE_OBS_NAMES = ["sliding_door", "drawer", "button", "switch", "lightbulb", "green_light"] + [
    f"{block}_block_{k}" for block in ("red", "blue", "pink") for k in ("x", "y", "z", "rx", "ry", "rz")
]
ACTION_NAMES = ["dx", "dy", "dz", "drx", "dry", "drz", "gripper"]

SPLITS = ("training", "validation")


def load_annotations(split_dir) -> dict:
    """A split's ``lang_annotations/auto_lang_ann.npy``, as calvin_agent loads it."""
    path = Path(split_dir) / "lang_annotations" / "auto_lang_ann.npy"
    return np.load(path, allow_pickle=True).item()


def _save(path: Path, value) -> None:
    """``np.save`` through a temporary sibling and a rename: never half-written."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".npy")
    try:
        with os.fdopen(fd, "wb") as f:
            np.save(f, value, allow_pickle=True)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _vectors(encode: Callable[[Sequence[str]], np.ndarray], sentences: Sequence[str]) -> np.ndarray:
    if not sentences:
        return np.zeros((0, 1, 0), dtype=np.float32)
    v = np.asarray(encode(list(sentences)), dtype=np.float32)
    if v.ndim != 2 or v.shape[0] != len(sentences):
        raise ValueError(f"the encoder returned shape {v.shape}, expected [{len(sentences)}, D]")
    if not np.all(np.isfinite(v)):
        raise ValueError("the encoder returned non-finite numbers")
    # CALVIN's embeddings are [annotations, 1, D].
    return v[:, None, :]


def embed(dataset_dir, encode: Optional[Callable[[Sequence[str]], np.ndarray]] = None, model: str = "all-MiniLM-L6-v2") -> None:
    """Adds ``language.emb`` to each split's annotations, and the validation split's
    ``embeddings.npy`` (each task's eval instruction, what CALVIN's rollouts condition on).

    ``encode`` maps a list of sentences to an array ``[N, D]``; without it,
    sentence-transformers' ``model`` is loaded (it must be installed, and the model available
    locally or downloadable).
    """
    if encode is None:
        try:
            from sentence_transformers import SentenceTransformer
        except ImportError as e:
            raise RuntimeError("embed needs sentence-transformers (pip install sentence-transformers), or pass encode=") from e
        encode = SentenceTransformer(model).encode
    root = Path(dataset_dir)
    found = False
    for split in SPLITS:
        path = root / split / "lang_annotations" / "auto_lang_ann.npy"
        if not path.exists():
            continue
        found = True
        ann = load_annotations(root / split)
        ann["language"]["emb"] = _vectors(encode, ann["language"]["ann"])
        _save(path, ann)
        if split == "validation":
            table = tasks()
            vectors = _vectors(encode, [t["instruction"] for t in table])
            evals = {t["name"]: {"emb": vectors[i : i + 1], "ann": [t["instruction"]]} for i, t in enumerate(table)}
            _save(path.parent / "embeddings.npy", evals)
    if not found:
        raise FileNotFoundError(f"{root}: no training/ or validation/ lang_annotations/auto_lang_ann.npy (is it a `playtable dataset` folder?)")


def subtasks(dataset_dir) -> list:
    """Every subtask the expert attempted (``subtasks.jsonl``): ``split``, ``chain``, ``start``
    and ``end`` frame (the frame at which its check passed, or its last), ``task``, ``done``,
    and ``ann`` (the training instruction its language window carries, for the done ones)."""
    import json

    path = Path(dataset_dir) / "subtasks.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def to_lerobot(dataset_dir, out, repo_id: str = "playtable/calvin_D", split: str = "training") -> int:
    """Writes a LeRobotDataset (codebase v3.0) at ``out`` with lerobot's own writer, from a
    CALVIN-format ``playtable dataset`` folder; returns the number of episodes.

    One episode per subtask the expert finished: its frames from the subtask's first up to
    (not including) the frame at which its check passed, each with the training instruction
    of its language window as ``task``. Failed attempts are left out (they are play, not
    demonstrations). Features: ``observation.images.static`` (200x200) and
    ``observation.images.gripper`` (84x84) as images, ``observation.state`` (robot_obs, 15),
    ``observation.environment_state`` (scene_obs, 24), ``action`` (rel_actions, 7), at 30 fps.
    ``out`` must not exist (lerobot creates it).
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(dataset_dir)
    frames_dir = root / split
    with np.load(frames_dir / "episode_0000000.npz") as first:
        static_shape = tuple(first["rgb_static"].shape)
        gripper_shape = tuple(first["rgb_gripper"].shape)
        n_scene = first["scene_obs"].shape[0]
    features = {
        "observation.images.static": {"dtype": "image", "shape": static_shape, "names": ["height", "width", "channel"]},
        "observation.images.gripper": {"dtype": "image", "shape": gripper_shape, "names": ["height", "width", "channel"]},
        "observation.state": {"dtype": "float32", "shape": (15,), "names": ROBOT_OBS_NAMES},
        "observation.environment_state": {
            "dtype": "float32",
            "shape": (n_scene,),
            "names": SCENE_OBS_NAMES if n_scene == len(SCENE_OBS_NAMES) else None,
        },
        "action": {"dtype": "float32", "shape": (7,), "names": ACTION_NAMES},
    }
    ds = LeRobotDataset.create(repo_id, fps=30, features=features, root=out, robot_type="franka", use_videos=False)
    episodes = 0
    try:
        for s in subtasks(root):
            if s["split"] != split or not s["done"]:
                continue
            for k in range(s["start"], s["end"]):
                with np.load(frames_dir / f"episode_{k:07d}.npz") as f:
                    ds.add_frame(
                        {
                            "observation.images.static": f["rgb_static"],
                            "observation.images.gripper": f["rgb_gripper"],
                            "observation.state": f["robot_obs"],
                            "observation.environment_state": f["scene_obs"],
                            "action": f["rel_actions"],
                            "task": s["ann"],
                        }
                    )
            ds.save_episode()
            episodes += 1
    finally:
        ds.finalize()
    return episodes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m playtable.datasets", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    e = sub.add_parser("embed", help="add language embeddings to a CALVIN-format dataset")
    e.add_argument("dir")
    e.add_argument("--model", default="all-MiniLM-L6-v2", help="a sentence-transformers model name or path")
    lr = sub.add_parser("lerobot", help="write a LeRobotDataset (v3.0) from a CALVIN-format dataset, with lerobot's writer")
    lr.add_argument("dir", help="a `playtable dataset --format calvin` folder")
    lr.add_argument("out", help="the LeRobotDataset root to create (must not exist)")
    lr.add_argument("--repo-id", default="playtable/calvin_D")
    lr.add_argument("--split", default="training", choices=SPLITS)
    args = parser.parse_args(argv)
    try:
        if args.command == "embed":
            embed(args.dir, model=args.model)
        else:
            n = to_lerobot(args.dir, args.out, repo_id=args.repo_id, split=args.split)
            print(f"{args.out}: {n} episodes (LeRobotDataset v3.0)")
    except (RuntimeError, FileNotFoundError, FileExistsError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
