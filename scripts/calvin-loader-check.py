"""Loads a `playtable dataset --format calvin` folder with calvin_agent's own DiskDataset
(vision and language), and with the transforms its statistics.yaml sets, and checks the
windows it yields. Run by scripts/calvin-loader-test.sh; argv: DATASET_DIR CALVIN_ROOT."""

import sys
from pathlib import Path

import numpy as np

dataset, calvin_root = Path(sys.argv[1]), Path(sys.argv[2])
sys.path.insert(0, str(calvin_root / "calvin_models"))

import torch  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from calvin_agent.datasets.disk_dataset import DiskDataset  # noqa: E402
from calvin_agent.datasets.utils.episode_utils import load_dataset_statistics  # noqa: E402

conf = calvin_root / "calvin_models" / "conf" / "datamodule"
obs_space = OmegaConf.load(conf / "observation_space" / "lang_rgbd_both_rel_act.yaml")
proprio = OmegaConf.load(conf / "proprioception_dims" / "robot_full.yaml")

# The transforms calvin_agent would use, updated from this dataset's statistics.yaml.
transforms = OmegaConf.load(conf / "transforms" / "play_basic.yaml")
transforms = load_dataset_statistics(dataset / "training", dataset / "validation", transforms)
mean = list(transforms.train.robot_obs[0].mean)
assert len(mean) == 15, f"statistics.yaml did not reach the transforms: {mean}"
print("statistics.yaml read by load_dataset_statistics: robot_obs mean has", len(mean), "numbers")

checked = 0
for split in ("training", "validation"):
    for key, lo, hi in (("vis", 16, 32), ("lang", 16, 32)):
        ds = DiskDataset(
            datasets_dir=dataset / split,
            obs_space=obs_space,
            proprio_state=proprio,
            key=key,
            lang_folder="lang_annotations",
            num_workers=0,
            min_window_size=lo,
            max_window_size=hi,
        )
        assert len(ds) > 0, (split, key)
        for idx in [0, len(ds) // 2, len(ds) - 1]:
            item = ds[idx]
            w = item["actions"].shape[0]
            assert w == hi, (split, key, w)  # padded to the largest window
            assert item["rgb_obs"]["rgb_static"].shape == (w, 3, 200, 200), item["rgb_obs"]["rgb_static"].shape
            assert item["rgb_obs"]["rgb_gripper"].shape == (w, 3, 84, 84)
            assert item["depth_obs"]["depth_static"].shape == (w, 200, 200)
            assert item["depth_obs"]["depth_gripper"].shape == (w, 84, 84)
            assert item["robot_obs"].shape == (w, 15)
            assert item["actions"].shape == (w, 7)
            assert torch.all(item["actions"].abs() <= 1.0)
            assert item["state_info"]["scene_obs"].shape == (w, 24)
            if key == "lang":
                assert item["lang"].ndim >= 1 and item["lang"].numel() > 0, item["lang"].shape
                assert torch.isfinite(item["lang"]).all()
            checked += 1
        print(f"{split:<10} {key:<4} {len(ds):>6} windows, shapes as calvin_agent expects")
print(f"ok: {checked} windows checked")
