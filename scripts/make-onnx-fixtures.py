#!/usr/bin/env python3
"""Makes tests/fixtures/onnx/: a small MLP and a small CNN exported with torch.onnx.export,
so the Rust tests prove that the common exporter's operators run in tract without torch.

Each model comes with `NAME.expected.json`: torch's output for one fixed input, which
tests/onnx.rs compares with tract's. The input is a formula both sides compute (no large
arrays in the JSON): robot_obs[i] = 0.1 * sin(i + 1), scene_obs[i] = 0.05 * cos(i),
rgb_static[y, x, c] = (7y + 3x + 11c) % 256, task_index = 3.

    scripts/make-onnx-fixtures.py [OUT_DIR]     # needs torch and onnx (scripts/onnx-torch-test.sh)

Seeded (torch.manual_seed(0)); rerunning gives the same weights on the same torch version.
"""

import json
import math
import pathlib
import sys

import torch
from torch import nn

OUT = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/onnx")
TASKS = 34


def fixed_inputs():
    robot = torch.tensor([[0.1 * math.sin(i + 1) for i in range(15)]], dtype=torch.float32)
    scene = torch.tensor([[0.05 * math.cos(i) for i in range(24)]], dtype=torch.float32)
    y = torch.arange(200).view(200, 1, 1)
    x = torch.arange(200).view(1, 200, 1)
    c = torch.arange(3).view(1, 1, 3)
    rgb = ((7 * y + 3 * x + 11 * c) % 256).to(torch.uint8).unsqueeze(0)
    task = torch.tensor([3], dtype=torch.int64)
    return robot, scene, rgb, task


class Mlp(nn.Module):
    """State policy: robot_obs + scene_obs + one-hot task -> a relative action in [-1, 1]."""

    def __init__(self):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(15 + 24 + TASKS, 64), nn.ReLU(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 7)
        )

    def forward(self, robot_obs, scene_obs, task_index):
        onehot = nn.functional.one_hot(task_index, TASKS).to(robot_obs.dtype)
        return torch.tanh(self.net(torch.cat([robot_obs, scene_obs, onehot], dim=1)))


class Cnn(nn.Module):
    """Vision policy: rgb_static (uint8 HWC) + robot_obs -> a chunk of 4 relative actions."""

    def __init__(self):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(3, 8, 5, stride=4), nn.ReLU(),
            nn.Conv2d(8, 16, 3, stride=2), nn.BatchNorm2d(16), nn.ReLU(),
            nn.AdaptiveAvgPool2d(1), nn.Flatten(),
        )
        self.head = nn.Linear(16 + 15, 4 * 7)

    def forward(self, rgb_static, robot_obs):
        x = rgb_static.permute(0, 3, 1, 2).to(torch.float32) / 255.0
        z = torch.cat([self.conv(x), robot_obs], dim=1)
        return torch.tanh(self.head(z)).view(-1, 4, 7)


def export(model, name, inputs, input_names, metadata):
    model.eval()
    path = OUT / f"{name}.onnx"
    torch.onnx.export(
        model, inputs, str(path), input_names=input_names, output_names=["action"],
        dynamic_axes={n: {0: "batch"} for n in input_names + ["action"]}, opset_version=17,
    )
    import onnx

    m = onnx.load(str(path))
    for k, v in metadata.items():
        entry = m.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.save(m, str(path))
    with torch.no_grad():
        out = model(*inputs)
    expected = {"inputs": input_names, "action": out.reshape(-1).tolist(), "shape": list(out.shape)}
    (OUT / f"{name}.expected.json").write_text(json.dumps(expected, indent=1) + "\n")
    print(f"{path}: {path.stat().st_size} bytes, output {list(out.shape)}")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(0)
    robot, scene, rgb, task = fixed_inputs()
    mlp = Mlp()
    export(mlp, "mlp", (robot, scene, task), ["robot_obs", "scene_obs", "task_index"], {})
    cnn = Cnn()
    # Non-trivial batch-norm statistics, so the test sees them folded correctly.
    with torch.no_grad():
        cnn.conv[3].running_mean.uniform_(-0.5, 0.5)
        cnn.conv[3].running_var.uniform_(0.5, 2.0)
    export(cnn, "cnn", (rgb, robot), ["rgb_static", "robot_obs"], {"playtable.execute": "2"})


if __name__ == "__main__":
    main()
