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
weights. Checkpoints go to OUT.ckpt after every epoch. `--chains N` trains on the first N
chains only (the data-size curve in the README).
"""

import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (TASKS, arguments, bc_loss, chunks, export, fit, jitter, robot_features,  # noqa: E402
                    scene_features, seed_everything, squash, subtasks, task_names)


def load(dataset: Path, split: str, names: list, chunk: int, limit_chains=None):
    """Inputs, task indices and action chunks of every finished subtask's frames."""
    robot, scene, task, action = [], [], [], []
    for k, start, end in subtasks(dataset, split, names, limit_chains):
        acts = []
        for i in range(start, end):
            with np.load(dataset / split / f"episode_{i:07d}.npz") as f:
                robot.append(f["robot_obs"])
                scene.append(f["scene_obs"])
                acts.append(f["rel_actions"])
            task.append(k)
        action.append(chunks(np.stack(acts), chunk))
    return (np.stack(robot), np.stack(scene), np.array(task, dtype=np.int64), np.concatenate(action))


def features(robot_obs, scene_obs):
    return torch.cat([robot_features(robot_obs), scene_features(scene_obs)], dim=1)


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

    def logits(self, robot_obs, scene_obs, task_index, noise: float = 0.0, gen=None):
        x = jitter((features(robot_obs, scene_obs) - self.mean) / self.std, noise, gen)
        onehot = nn.functional.one_hot(task_index, TASKS).to(x.dtype)
        return self.net(torch.cat([x, onehot], dim=1)).view(-1, self.chunk, 7)

    def forward(self, robot_obs, scene_obs, task_index):
        return squash(self.logits(robot_obs, scene_obs, task_index))


def main() -> None:
    args = arguments(__doc__, epochs=40, batch=256, hidden=256, lr=1e-3).parse_args()
    gen = seed_everything(args.seed, args.threads)

    names = task_names(args.dataset)
    robot, scene, task, action = (torch.from_numpy(a) for a in
                                  load(args.dataset, "training", names, args.chunk, args.chains))
    n = len(task)
    feats = features(robot, scene)
    mean, std = feats.mean(0), feats.std(0).clamp_min(1e-3)
    model = StatePolicy(feats.shape[1], args.hidden, mean, std, args.chunk)
    print(f"{n} frames from {args.dataset}, {feats.shape[1]} features; {args.epochs} epochs", flush=True)
    progress = fit(model, n, lambda i: bc_loss(model.logits(robot[i], scene[i], task[i], args.noise, gen), action[i]),
                   args, gen)

    chains = f"first {args.chains} chains" if args.chains else "all chains"
    export(model, {"robot_obs": robot[:1], "scene_obs": scene[:1], "task_index": task[:1]}, args.out,
           args.execute, f"{args.dataset.name} ({chains}): {n} frames, seed {args.seed}, {args.epochs} epochs")
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes) in {progress.elapsed():.0f} s", flush=True)


if __name__ == "__main__":
    main()
