"""Opens a LeRobotDataset written by `python -m playtable.datasets lerobot` with lerobot's own
`LeRobotDataset(repo_id, root=DIR)` and checks that frames read back equal the CALVIN-format
frames they came from: images, state, environment state, action and task. Run by
scripts/lerobot-test.sh; argv: CALVIN_DIR LEROBOT_DIR."""

import json
import sys
from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset

calvin, root = Path(sys.argv[1]), Path(sys.argv[2])
ds = LeRobotDataset("playtable/calvin_D", root=root)
info = json.loads((root / "meta" / "info.json").read_text())
assert info["codebase_version"] == "v3.0", info["codebase_version"]
assert info["fps"] == 30

subtasks = [json.loads(l) for l in (calvin / "subtasks.jsonl").read_text().splitlines()]
done = [s for s in subtasks if s["split"] == "training" and s["done"]]
assert ds.num_episodes == len(done), (ds.num_episodes, len(done))
assert ds.num_frames == sum(s["end"] - s["start"] for s in done), ds.num_frames

index = 0
checked = 0
for episode, s in enumerate(done):
    length = s["end"] - s["start"]
    for k in sorted({0, length // 2, length - 1}):
        item = ds[index + k]
        with np.load(calvin / "training" / f"episode_{s['start'] + k:07d}.npz") as f:
            assert int(item["episode_index"]) == episode
            assert int(item["frame_index"]) == k
            assert item["task"] == s["ann"], (item["task"], s["ann"])
            np.testing.assert_array_equal(item["observation.state"].numpy(), f["robot_obs"])
            np.testing.assert_array_equal(item["observation.environment_state"].numpy(), f["scene_obs"])
            np.testing.assert_array_equal(item["action"].numpy(), f["rel_actions"])
            for key, name in (("observation.images.static", "rgb_static"), ("observation.images.gripper", "rgb_gripper")):
                img = item[key].numpy()  # C x H x W, float in [0, 1]
                back = np.round(img.transpose(1, 2, 0) * 255).astype(np.uint8)
                np.testing.assert_array_equal(back, f[name], err_msg=key)
        checked += 1
    index += length
stats = json.loads((root / "meta" / "stats.json").read_text())
assert len(stats["observation.state"]["mean"]) == 15
print(f"ok: LeRobotDataset opened {ds.num_episodes} episodes, {ds.num_frames} frames; {checked} frames equal their CALVIN-format sources")
