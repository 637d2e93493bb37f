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
from common import (TASKS, Progress, arguments, bc_loss, chunks, export, robot_features, scene_features,  # noqa: E402
                    seed_everything, squash, subtasks, task_names)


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
        x = (features(robot_obs, scene_obs) - self.mean) / self.std
        if noise:
            # Training only: Gaussian noise on the standardized inputs, so that states a little
            # off the expert's path still map to its actions.
            x = x + noise * torch.randn(x.shape, generator=gen)
        onehot = nn.functional.one_hot(task_index, TASKS).to(x.dtype)
        return self.net(torch.cat([x, onehot], dim=1)).view(-1, self.chunk, 7)

    def forward(self, robot_obs, scene_obs, task_index):
        return squash(self.logits(robot_obs, scene_obs, task_index))


def main() -> None:
    p = arguments(__doc__, epochs=40, batch=256, hidden=256, lr=1e-3)
    p.add_argument("--noise", type=float, default=0.0,
                   help="std of Gaussian noise added to the standardized inputs in training")
    args = p.parse_args()
    gen = seed_everything(args.seed, args.threads)

    names = task_names(args.dataset)
    robot, scene, task, action = (torch.from_numpy(a) for a in
                                  load(args.dataset, "training", names, args.chunk, args.chains))
    n = len(task)
    feats = features(robot, scene)
    mean, std = feats.mean(0), feats.std(0).clamp_min(1e-3)
    model = StatePolicy(feats.shape[1], args.hidden, mean, std, args.chunk)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=args.epochs)
    batches = (n + args.batch - 1) // args.batch
    progress = Progress(args.epochs, batches)
    print(f"{n} frames from {args.dataset}, {feats.shape[1]} features; {args.epochs} epochs", flush=True)
    for epoch in range(args.epochs):
        order = torch.randperm(n, generator=gen)
        total = 0.0
        for b in range(batches):
            i = order[b * args.batch:(b + 1) * args.batch]
            loss = bc_loss(model.logits(robot[i], scene[i], task[i], args.noise, gen), action[i])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(i)
            progress.batch(epoch, b + 1, loss.item())
        sched.step()
        progress.epoch(epoch, total / n)
        torch.save({"model": model.state_dict(), "epoch": epoch + 1, "args": vars(args)}, str(args.out) + ".ckpt")

    chains = f"first {args.chains} chains" if args.chains else "all chains"
    export(model, {"robot_obs": robot[:1], "scene_obs": scene[:1], "task_index": task[:1]}, args.out,
           args.execute, f"{args.dataset.name} ({chains}): {n} frames, seed {args.seed}, {args.epochs} epochs")
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes) in {progress.elapsed():.0f} s", flush=True)


if __name__ == "__main__":
    main()
