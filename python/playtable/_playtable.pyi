"""Type stubs of the native module (the Rust core)."""

from typing import Any, Callable, Optional

import numpy as np
import numpy.typing as npt

__version__: str

class World:
    """The simulated play table of one scene; with ``render=True`` also its cameras."""

    def __init__(self, scene: str = "D", render: bool = True) -> None: ...
    def reset_random(self, seed: int) -> None:
        """Neutral robot, seeded random block layout."""
    def reset_obs(self, robot_obs: list[float], scene_obs: list[float]) -> None:
        """Reset from CALVIN's vectors (15 and 24 numbers)."""
    def reset_state(self, state_json: str) -> None:
        """Reset to a CALVIN symbolic state given as JSON."""
    def step(self, kind: str, action: list[float]) -> None:
        """One control step: ``kind`` is cartesian_rel, cartesian_abs, joint_rel or joint_abs."""
    def robot_obs(self) -> npt.NDArray[np.float32]: ...
    def scene_obs(self) -> npt.NDArray[np.float32]: ...
    def images(self) -> dict[str, dict[str, np.ndarray]]:
        """``{"rgb_obs": {"rgb_static": HxWx3 uint8, ...}, "depth_obs": {"depth_static": HxW float32, ...}}``."""
    def camera_shapes(self) -> dict[str, tuple[int, int]]: ...
    def completed(self) -> list[str]:
        """Tasks done since the last reset."""
    def explain_task(self, task: str) -> Optional[str]:
        """``None`` when ``task`` is done since the last reset, else why not."""
    def snapshot_json(self) -> str: ...
    def control_period(self) -> float: ...

def evaluate(
    policy: Any,
    scene: str = "D",
    chains: int = 1000,
    seed: int = 0,
    sequences: Optional[str] = None,
    jobs: int = 1,
    record: str = "failures",
    out: Optional[str] = None,
    max_recordings: int = 10,
    policy_name: Optional[str] = None,
    shard: Optional[tuple[int, int]] = None,
) -> dict[str, Any]: ...
def merge(dirs: list[str], out: str) -> dict[str, Any]: ...
def tasks() -> list[dict[str, Any]]: ...
def instructions(task: str) -> list[str]: ...
def explain(
    start_robot_obs: list[float],
    start_scene_obs: list[float],
    end_robot_obs: list[float],
    end_scene_obs: list[float],
    scene: str = "D",
) -> dict[str, Any]: ...

class VecWorld:
    """N worlds of one scene stepped with one call, all cameras rendered in one submission."""

    def __init__(
        self, num_envs: int, scene: str = "D", render: bool = True, threads: int = 1, max_episode_steps: Optional[int] = None
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    def reset_random(self, i: int, seed: int) -> None:
        """Rebuilds world ``i``: neutral robot, seeded random block layout."""
    def reset_obs(self, i: int, robot_obs: list[float], scene_obs: list[float]) -> None:
        """Rebuilds world ``i`` from CALVIN's state vectors."""
    def reset_state(self, i: int, state_json: str) -> None:
        """Rebuilds world ``i`` at a CALVIN symbolic state (JSON)."""
    def step(
        self,
        kind: str,
        actions: np.ndarray,
        mask: Optional[list[bool]] = None,
        tasks: Optional[list[Optional[str]]] = None,
    ) -> Optional[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[int]]]:
        """Steps the worlds of ``mask`` (all by default) by their rows of ``actions`` (N x len);
        with ``tasks``, then judges every world as ``judge`` does and returns the step's
        rewards, terminated, truncated (``[N]`` arrays), the tasks each world completed since
        its reset (an object array of lists) and the worlds whose episode ended."""
    def robot_obs(self) -> np.ndarray:
        """N x 15 float32."""
    def scene_obs(self) -> np.ndarray:
        """N x 24 float32."""
    def images(self) -> dict[str, dict[str, np.ndarray]]:
        """``{"rgb_obs": {"rgb_NAME": N x H x W x 3}, "depth_obs": {"depth_NAME": N x H x W}}``."""
    def judge(self, tasks: list[Optional[str]]) -> tuple[np.ndarray, np.ndarray]:
        """Per world, whether its task is done since its reset, and every task done since."""
