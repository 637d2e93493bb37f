#!/usr/bin/env python3
"""Behaviour cloning of the vision baseline on a `playtable dataset --format calvin` folder:
rgb_static + rgb_gripper + robot_obs + the task (one-hot over the 34 tasks) -> CALVIN's
relative action, then an ONNX export that playtable runs in-process (`--policy onnx:OUT`; the
runtime renders both cameras for a model with image inputs).

    python examples/train/train_vision.py DATASET_DIR --out vision.onnx [--epochs 20] [--seed 0]

The dataset needs images (`playtable dataset` without `--no-images`; `--no-depth` is fine:
depth is not read). Frames: every finished subtask's, as for the state baseline.

Model (small on purpose: 1.4 M parameters, ~17 M multiply-adds per call): the static camera
averaged down 2x to 100x100, each camera through three strided convolutions (8x8 stride 4,
then 3x3 stride 2 twice) and a linear layer (flattening, not pooling, keeps where things
are), then
an MLP over both image features, robot_obs (angles as sin/cos, standardized in-graph) and the
one-hot task, predicting a chunk of 8 relative actions of which the runtime executes 4.
Training shifts each image by up to 4 pixels (replicate padding, as DrQ does), the one
augmentation that mattered most for pixel-based BC in the literature; none at test time.
The graph takes the runtime's uint8 HWC images as they are: the casts, the layout change,
the scaling and the 2x average are inside it.

Memory: images are held as uint8 (the static one already halved): ~50 KB per frame, 3.2 GB
for the 63k frames of 200 chains (6.5 GB peak for the process). Seeded like the state
baseline; with `--threads 2` (what baselines/vision.onnx used) results depend on that count.
"""

import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (TASKS, arguments, bc_loss, chunks, export, fit, jitter, robot_features,  # noqa: E402
                    seed_everything, squash, subtasks, task_names)


def halve(img: np.ndarray) -> np.ndarray:
    """[H, W, 3] uint8 -> [H/2, W/2, 3] uint8, the mean of each 2x2 block (rounded)."""
    # Four strided views summed (not a reshape and a sum over axes: 30x faster, same numbers).
    x = img.astype(np.uint16)
    return (x[0::2, 0::2] + x[1::2, 0::2] + x[0::2, 1::2] + x[1::2, 1::2] + 2) // 4


def load(dataset: Path, split: str, names: list, chunk: int, limit_chains=None):
    static, gripper, robot, task, action = [], [], [], [], []
    todo = subtasks(dataset, split, names, limit_chains)
    for n, (k, start, end) in enumerate(todo):
        acts = []
        for i in range(start, end):
            with np.load(dataset / split / f"episode_{i:07d}.npz") as f:
                if "rgb_static" not in f.files:
                    sys.exit(f"{dataset / split / f'episode_{i:07d}.npz'}: no rgb_static "
                             "(made with --no-images? the vision baseline needs the cameras)")
                static.append(halve(f["rgb_static"]).astype(np.uint8))
                gripper.append(f["rgb_gripper"])
                robot.append(f["robot_obs"])
                acts.append(f["rel_actions"])
            task.append(k)
        action.append(chunks(np.stack(acts), chunk))
        if sys.stderr.isatty():
            sys.stderr.write(f"\rloading {n + 1}/{len(todo)} subtasks, {len(robot)} frames")
    if sys.stderr.isatty():
        sys.stderr.write("\r\033[K")
    return (np.stack(static), np.stack(gripper), np.stack(robot), np.array(task, dtype=np.int64),
            np.concatenate(action))


def encoder(size: int, out: int) -> nn.Sequential:
    """An 8x8 stride-4 convolution (as DQN's) then two 3x3 stride-2 ones, and a linear layer
    over the flattened map."""
    layers, c_in = [], 3
    for c, k, stride, pad in [(32, 8, 4, 2), (64, 3, 2, 1), (64, 3, 2, 1)]:
        layers += [nn.Conv2d(c_in, c, k, stride=stride, padding=pad), nn.ReLU()]
        c_in, size = c, (size + 2 * pad - k) // stride + 1
    return nn.Sequential(*layers, nn.Flatten(), nn.Linear(c_in * size * size, out), nn.ReLU())


class VisionPolicy(nn.Module):
    def __init__(self, mean: torch.Tensor, std: torch.Tensor, chunk: int, hidden: int):
        super().__init__()
        self.chunk = chunk
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)
        self.static = encoder(100, 256)
        self.gripper = encoder(84, 128)
        self.head = nn.Sequential(
            nn.Linear(256 + 128 + mean.shape[0] + TASKS, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, 7 * chunk),
        )

    @staticmethod
    def pixels(img):
        """uint8 [B, H, W, 3] -> float [B, 3, H, W] in [-0.5, 0.5]."""
        return img.permute(0, 3, 1, 2).to(torch.float32) / 255.0 - 0.5

    def logits(self, static_half, rgb_gripper, robot_obs, task_index, noise: float = 0.0, gen=None):
        """From the static image already halved (training holds it so)."""
        x = jitter((robot_features(robot_obs) - self.mean) / self.std, noise, gen)
        onehot = nn.functional.one_hot(task_index, TASKS).to(x.dtype)
        z = torch.cat([self.static(static_half), self.gripper(rgb_gripper), x, onehot], dim=1)
        return self.head(z).view(-1, self.chunk, 7)

    def forward(self, rgb_static, rgb_gripper, robot_obs, task_index):
        static_half = nn.functional.avg_pool2d(self.pixels(rgb_static), 2)
        return squash(self.logits(static_half, self.pixels(rgb_gripper), robot_obs, task_index))


def shift(x: torch.Tensor, pad: int, gen: torch.Generator) -> torch.Tensor:
    """Each image of [B, C, H, W] moved by a random whole number of pixels in [-pad, pad] along
    each axis, the border replicated."""
    b, _, h, w = x.shape
    padded = nn.functional.pad(x, (pad, pad, pad, pad), mode="replicate")
    dx = torch.randint(0, 2 * pad + 1, (b,), generator=gen)
    dy = torch.randint(0, 2 * pad + 1, (b,), generator=gen)
    rows = (dy[:, None] + torch.arange(h)[None, :])[:, None, :, None].expand(b, x.shape[1], h, w + 2 * pad)
    cols = (dx[:, None] + torch.arange(w)[None, :])[:, None, None, :].expand(b, x.shape[1], h, w)
    return padded.gather(2, rows).gather(3, cols)


def main() -> None:
    p = arguments(__doc__, epochs=20, batch=64, hidden=256, lr=3e-4)
    p.add_argument("--shift", type=int, default=4, help="random image shift in pixels (0: none)")
    args = p.parse_args()
    gen = seed_everything(args.seed, args.threads)

    names = task_names(args.dataset)
    static, gripper, robot, task, action = (torch.from_numpy(a) for a in
                                            load(args.dataset, "training", names, args.chunk, args.chains))
    n = len(task)
    feats = robot_features(robot)
    model = VisionPolicy(feats.mean(0), feats.std(0).clamp_min(1e-3), args.chunk, args.hidden)
    params = sum(q.numel() for q in model.parameters())
    print(f"{n} frames from {args.dataset}; {params} parameters; {args.epochs} epochs", flush=True)

    def loss_of(i):
        s, g = model.pixels(static[i]), model.pixels(gripper[i])
        if args.shift:
            s, g = shift(s, args.shift, gen), shift(g, args.shift, gen)
        return bc_loss(model.logits(s, g, robot[i], task[i], args.noise, gen), action[i])

    progress = fit(model, n, loss_of, args, gen)

    # The export's inputs are what the runtime feeds: full-size uint8 images.
    full = torch.zeros((1, 200, 200, 3), dtype=torch.uint8)
    chains = f"first {args.chains} chains" if args.chains else "all chains"
    export(model, {"rgb_static": full, "rgb_gripper": gripper[:1], "robot_obs": robot[:1], "task_index": task[:1]},
           args.out, args.execute, f"{args.dataset.name} ({chains}): {n} frames, seed {args.seed}, "
           f"{args.epochs} epochs")
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes) in {progress.elapsed():.0f} s", flush=True)


if __name__ == "__main__":
    main()
