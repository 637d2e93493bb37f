from typing import Any, Optional, Sequence, Union

import gymnasium as gym
import numpy as np

from ._playtable import World as World, __version__ as __version__

def tasks() -> list[dict[str, Any]]: ...
def instructions(task: str) -> list[str]: ...
def explain(start: dict[str, Any], end: dict[str, Any], scene: str = "D") -> dict[str, Any]: ...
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
def merge(dirs: Sequence[str], out: str) -> dict[str, Any]: ...

class VectorEnv(gym.vector.VectorEnv):
    def __init__(
        self,
        num_envs: int,
        scene: str = "D",
        seed: int = 0,
        render: bool = True,
        task: Union[None, str, Sequence[Optional[str]]] = None,
        max_episode_steps: int = 360,
        autoreset_mode: Union[str, gym.vector.AutoresetMode] = ...,
        threads: int = 1,
        render_mode: Optional[str] = None,
    ) -> None: ...
    def set_task(self, task: Union[None, str, Sequence[Optional[str]]]) -> None: ...
    def reset(
        self, *, seed: Union[None, int, Sequence[Optional[int]]] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[dict[str, Any], dict[str, Any]]: ...
    def step(self, actions: np.ndarray) -> tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]: ...
    def render(self) -> Optional[np.ndarray]: ...

class Env(gym.Env):
    def __init__(self, scene: str = "D", seed: int = 0, render: bool = True, task: Optional[str] = None, render_mode: Optional[str] = None) -> None: ...
    def set_task(self, task: Optional[str]) -> None: ...
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None) -> tuple[dict[str, Any], dict[str, Any]]: ...
    def step(self, action: Union[np.ndarray, list[float], dict[str, Any]]) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]: ...
    def render(self) -> Optional[np.ndarray]: ...
