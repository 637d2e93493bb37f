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

__all__ = ["load_annotations", "embed", "SPLITS"]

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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m playtable.datasets", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    e = sub.add_parser("embed", help="add language embeddings to a CALVIN-format dataset")
    e.add_argument("dir")
    e.add_argument("--model", default="all-MiniLM-L6-v2", help="a sentence-transformers model name or path")
    args = parser.parse_args(argv)
    try:
        embed(args.dir, model=args.model)
    except (RuntimeError, FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
