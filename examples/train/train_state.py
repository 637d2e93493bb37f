#!/usr/bin/env python3
"""Behaviour cloning of the state baseline on a `playtable dataset --format calvin` folder:
robot_obs + scene_obs + the task (one-hot over the 34 tasks) -> CALVIN's relative action,
then an ONNX export that playtable runs in-process (`--policy onnx:OUT`).

    python examples/train/train_state.py DATASET_DIR --out state.onnx [--epochs 40] [--seed 0]

Data: every finished subtask of the training split (`subtasks.jsonl`), its frames from the
subtask's first to the one before its check passed, each (robot_obs, scene_obs, task) paired
with the frame's executed `rel_actions`. Only those three arrays are read from each frame file
(npz entries load lazily), so images cost nothing here.

Model: angles (the TCP's and the blocks' Euler angles) enter as sin and cos, which keeps the
±π wrap of the TCP's roll from looking like a jump; inputs are standardized with the training
data's mean and std, baked into the exported graph, so the runtime feeds raw observations.
An MLP predicts the six motion numbers (mean squared error, outputs in [-1, 1]) and the gripper
(binary cross-entropy; exported as a number in [-1, 1], whose sign opens or closes).

Seeded (torch, numpy, the batch order): the same data, seed and torch version give the same
weights. Checkpoints go to OUT.ckpt after every epoch.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

TASKS = 34


def task_names(dataset: Path) -> list:
    """The task table's order (what `task_index` means to the runtime)."""
    try:
        import playtable

        return [t["name"] for t in playtable.tasks()]
    except ImportError:
        path = dataset / "tasks.json"
        if path.exists():
            return json.loads(path.read_text())
        sys.exit("needs playtable's Python package (for the task order), or DATASET/tasks.json "
                 "(`playtable tasks list --json`)")


def load(dataset: Path, split: str, names: list, chunk: int):
    """Inputs, task indices and actions of every finished subtask's frames."""
    lines = [json.loads(l) for l in (dataset / "subtasks.jsonl").read_text().splitlines() if l.strip()]
    robot, scene, task, action = [], [], [], []
    for s in lines:
        if s["split"] != split or not s["done"]:
            continue
        k = names.index(s["task"])
        acts = []
        for i in range(s["start"], s["end"]):
            with np.load(dataset / split / f"episode_{i:07d}.npz") as f:
                robot.append(f["robot_obs"])
                scene.append(f["scene_obs"])
                acts.append(f["rel_actions"])
            task.append(k)
        # Each frame's target: its action and the next chunk-1 of the subtask (the last one
        # repeated past its end).
        acts = np.stack(acts)
        for j in range(len(acts)):
            idx = np.minimum(np.arange(j, j + chunk), len(acts) - 1)
            action.append(acts[idx])
    if not robot:
        sys.exit(f"{dataset}: no finished subtasks in {split}/")
    return (np.stack(robot), np.stack(scene), np.array(task, dtype=np.int64), np.stack(action))


def features(robot_obs, scene_obs):
    """Angles as sin and cos: robot_obs[3:6] and each block's Euler angles."""
    parts = [robot_obs[:, 0:3], torch.sin(robot_obs[:, 3:6]), torch.cos(robot_obs[:, 3:6]), robot_obs[:, 6:15],
             scene_obs[:, 0:6]]
    for b in range(6, scene_obs.shape[1], 6):
        parts += [scene_obs[:, b:b + 3], torch.sin(scene_obs[:, b + 3:b + 6]), torch.cos(scene_obs[:, b + 3:b + 6])]
    return torch.cat(parts, dim=1)


class StatePolicy(nn.Module):
    def __init__(self, n_features: int, hidden: int, mean: torch.Tensor, std: torch.Tensor, chunk: int):
        super().__init__()
        self.chunk = chunk
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)
        self.net = nn.Sequential(
            nn.Linear(n_features + TASKS, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, 7 * chunk),
        )

    def logits(self, robot_obs, scene_obs, task_index):
        x = (features(robot_obs, scene_obs) - self.mean) / self.std
        onehot = nn.functional.one_hot(task_index, TASKS).to(x.dtype)
        return self.net(torch.cat([x, onehot], dim=1)).view(-1, self.chunk, 7)

    def forward(self, robot_obs, scene_obs, task_index):
        y = self.logits(robot_obs, scene_obs, task_index)
        # [batch, chunk, 7]; tanh(z/2) = 2σ(z) - 1 for the gripper.
        return torch.cat([torch.tanh(y[..., :6]), torch.tanh(y[..., 6:7] / 2)], dim=2)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dataset", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--chunk", type=int, default=8, help="actions predicted per call")
    p.add_argument("--execute", type=int, default=4, help="of which the runtime executes this many")
    args = p.parse_args()
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    torch.set_num_threads(args.threads)
    started = time.time()

    names = task_names(args.dataset)
    robot, scene, task, action = (torch.from_numpy(a) for a in load(args.dataset, "training", names, args.chunk))
    n = len(task)
    feats = features(robot, scene)
    mean, std = feats.mean(0), feats.std(0).clamp_min(1e-3)
    model = StatePolicy(feats.shape[1], args.hidden, mean, std, args.chunk)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=args.epochs)
    grip = (action[..., 6:7] > 0).to(torch.float32)
    gen = torch.Generator().manual_seed(args.seed)
    print(f"{n} frames from {args.dataset}, {feats.shape[1]} features; {args.epochs} epochs", flush=True)
    for epoch in range(args.epochs):
        order = torch.randperm(n, generator=gen)
        total = 0.0
        for b in range(0, n, args.batch):
            i = order[b:b + args.batch]
            y = model.logits(robot[i], scene[i], task[i])
            loss = nn.functional.mse_loss(torch.tanh(y[..., :6]), action[i][..., :6]) + \
                0.1 * nn.functional.binary_cross_entropy_with_logits(y[..., 6:7], grip[i])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(i)
        sched.step()
        print(f"epoch {epoch + 1:3d}/{args.epochs}  loss {total / n:.5f}  [{time.time() - started:.0f} s]", flush=True)
        torch.save({"model": model.state_dict(), "epoch": epoch + 1, "args": vars(args)}, str(args.out) + ".ckpt")

    model.eval()
    dummy = (robot[:1], scene[:1], task[:1])
    torch.onnx.export(model, dummy, str(args.out), input_names=["robot_obs", "scene_obs", "task_index"],
                      output_names=["action"], opset_version=17,
                      dynamic_axes={k: {0: "batch"} for k in ["robot_obs", "scene_obs", "task_index", "action"]})
    import onnx

    m = onnx.load(str(args.out))
    for k, v in {"playtable.action_type": "cartesian_rel", "playtable.execute": str(args.execute),
                 "playtable.trained_on": f"{args.dataset.name}: {n} frames, seed {args.seed}, {args.epochs} epochs"}.items():
        e = m.metadata_props.add()
        e.key, e.value = k, v
    onnx.save(m, str(args.out))
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes) in {time.time() - started:.0f} s", flush=True)


if __name__ == "__main__":
    main()
