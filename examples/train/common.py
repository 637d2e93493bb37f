"""What the baselines' training scripts share: the task order, the finished subtasks of a
`playtable dataset --format calvin` folder, action chunks, observation features, the training
loop's loss and the ONNX export with playtable's metadata.

Data comes from the CALVIN-format folder, not the LeRobot one: it is what `playtable dataset`
always writes (LeRobot is converted from it and needs lerobot and torch's video stack), its
`subtasks.jsonl` says which frames belong to which finished subtask, and each frame's npz
entries load lazily, so the state baseline never decodes an image.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

TASKS = 34


def task_names(dataset: Path) -> list:
    """The task table's order (what `task_index` means to the runtime): the folder's own
    `tasks.json` (`playtable dataset` writes it), else playtable's Python package."""
    path = dataset / "tasks.json"
    if path.exists():
        # `playtable tasks list --json` writes one object per task, in the runtime's order.
        return [t["name"] if isinstance(t, dict) else t for t in json.loads(path.read_text())]
    try:
        import playtable

        return [t["name"] for t in playtable.tasks()]
    except ImportError:
        sys.exit(f"{path}: missing (datasets written before it was added: "
                 "`playtable tasks list --json > DATASET/tasks.json`), and no playtable package")


def subtasks(dataset: Path, split: str, names: list, limit_chains=None):
    """(task index, first frame, end frame) of every finished subtask of a split, in order.
    `limit_chains` keeps the first N chains only (for data-size curves)."""
    path = dataset / "subtasks.jsonl"
    if not path.exists():
        sys.exit(f"{path}: missing (not a `playtable dataset` folder?)")
    out = []
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        s = json.loads(line)
        if s["split"] != split or not s["done"]:
            continue
        if limit_chains is not None and s["chain"] >= limit_chains:
            continue
        out.append((names.index(s["task"]), s["start"], s["end"]))
    if not out:
        sys.exit(f"{dataset}: no finished subtasks in {split}/")
    return out


def chunks(actions: np.ndarray, chunk: int) -> np.ndarray:
    """Each frame's target: its action and the next chunk-1 of the subtask (the last one
    repeated past its end). [T, 7] -> [T, chunk, 7]."""
    idx = np.minimum(np.arange(len(actions))[:, None] + np.arange(chunk)[None, :], len(actions) - 1)
    return actions[idx]


def robot_features(robot_obs):
    """robot_obs with the TCP's Euler angles as sin and cos (the ±π wrap of its roll would
    otherwise look like a jump)."""
    return torch.cat([robot_obs[:, 0:3], torch.sin(robot_obs[:, 3:6]), torch.cos(robot_obs[:, 3:6]),
                      robot_obs[:, 6:15]], dim=1)


def scene_features(scene_obs):
    """scene_obs with each block's Euler angles as sin and cos."""
    parts = [scene_obs[:, 0:6]]
    for b in range(6, scene_obs.shape[1], 6):
        parts += [scene_obs[:, b:b + 3], torch.sin(scene_obs[:, b + 3:b + 6]), torch.cos(scene_obs[:, b + 3:b + 6])]
    return torch.cat(parts, dim=1)


def squash(y):
    """Network outputs [batch, chunk, 7] -> actions: tanh for the six motion numbers, and for
    the gripper tanh(z/2) = 2σ(z) - 1, whose sign opens or closes."""
    return torch.cat([torch.tanh(y[..., :6]), torch.tanh(y[..., 6:7] / 2)], dim=2)


def bc_loss(y, target):
    """Mean squared error on the motion numbers, binary cross-entropy on the gripper."""
    grip = (target[..., 6:7] > 0).to(y.dtype)
    return nn.functional.mse_loss(torch.tanh(y[..., :6]), target[..., :6]) + \
        0.1 * nn.functional.binary_cross_entropy_with_logits(y[..., 6:7], grip)


def arguments(doc: str, epochs: int, batch: int, hidden: int, lr: float):
    """The options both training scripts take, with the script's own defaults."""
    import argparse

    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("dataset", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--epochs", type=int, default=epochs)
    p.add_argument("--batch", type=int, default=batch)
    p.add_argument("--hidden", type=int, default=hidden)
    p.add_argument("--lr", type=float, default=lr)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads (results depend on it: the committed models used 1)")
    p.add_argument("--chunk", type=int, default=8, help="actions predicted per call")
    p.add_argument("--execute", type=int, default=4, help="of which the runtime executes this many")
    p.add_argument("--chains", type=int, help="train on the first N chains of the dataset only")
    p.add_argument("--noise", type=float, default=0.0,
                   help="std of Gaussian noise added to the standardized state inputs in training")
    return p


def seed_everything(seed: int, threads: int) -> torch.Generator:
    torch.manual_seed(seed)
    np.random.seed(seed)
    torch.set_num_threads(threads)
    return torch.Generator().manual_seed(seed)


def fit(model: nn.Module, n: int, loss_of, args, gen: torch.Generator) -> "Progress":
    """The training loop both scripts share: AdamW (weight decay 1e-4) with cosine decay over
    `args.epochs`, a seeded shuffle of the `n` frames each epoch, `loss_of(indices)` per batch,
    and a checkpoint (`OUT.ckpt`) after every epoch. Returns the progress (for its clock)."""
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=args.epochs)
    batches = (n + args.batch - 1) // args.batch
    progress = Progress(args.epochs, batches)
    for epoch in range(args.epochs):
        model.train()
        order = torch.randperm(n, generator=gen)
        total = 0.0
        for b in range(batches):
            i = order[b * args.batch:(b + 1) * args.batch]
            loss = loss_of(i)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(i)
            progress.batch(epoch, b + 1, loss.item())
        sched.step()
        progress.epoch(epoch, total / n)
        torch.save({"model": model.state_dict(), "epoch": epoch + 1, "args": vars(args)}, str(args.out) + ".ckpt")
    return progress


def jitter(x: torch.Tensor, noise: float, gen: torch.Generator) -> torch.Tensor:
    """Training only: Gaussian noise on standardized inputs, so that states a little off the
    expert's path still map to its actions (the covariate shift behaviour cloning suffers)."""
    return x + noise * torch.randn(x.shape, generator=gen) if noise else x


class Progress:
    """A one-line progress bar on stderr (batches, loss, elapsed), and a line per epoch on stdout."""

    def __init__(self, epochs: int, batches: int):
        self.epochs, self.batches, self.started = epochs, batches, time.time()
        self.tty = sys.stderr.isatty()

    def batch(self, epoch: int, b: int, loss: float):
        if self.tty and (b % 10 == 0 or b == self.batches):
            done = int(30 * b / self.batches)
            sys.stderr.write(f"\repoch {epoch + 1}/{self.epochs} [{'#' * done}{'.' * (30 - done)}] "
                             f"{b}/{self.batches} loss {loss:.4f} {self.elapsed():.0f} s")
            sys.stderr.flush()

    def epoch(self, epoch: int, loss: float):
        if self.tty:
            sys.stderr.write("\r\033[K")
        print(f"epoch {epoch + 1:3d}/{self.epochs}  loss {loss:.5f}  [{self.elapsed():.0f} s]", flush=True)

    def elapsed(self) -> float:
        return time.time() - self.started


def export(model: nn.Module, inputs: dict, out: Path, execute: int, trained_on: str) -> None:
    """ONNX (opset 17, symbolic batch) with the metadata playtable's runtime reads:
    `playtable.action_type` and `playtable.execute` (docs/policies.md)."""
    import onnx

    model.eval()
    names = list(inputs)
    torch.onnx.export(model, tuple(inputs.values()), str(out), input_names=names, output_names=["action"],
                      opset_version=17, dynamic_axes={k: {0: "batch"} for k in names + ["action"]})
    m = onnx.load(str(out))
    for k, v in {"playtable.action_type": "cartesian_rel", "playtable.execute": str(execute),
                 "playtable.trained_on": trained_on}.items():
        e = m.metadata_props.add()
        e.key, e.value = k, v
    onnx.save(m, str(out))
