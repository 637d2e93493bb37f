"""``playtable.VectorEnv``: N play tables stepped in Rust with one call per step.

Gymnasium's vector API (``gymnasium.vector.VectorEnv``): batched observations (``obs["robot_obs"]``
is ``[N, 15]``, ``obs["rgb_obs"]["rgb_static"]`` is ``[N, 200, 200, 3]``), rewards, terminations
and truncations as ``[N]`` arrays. Each world behaves exactly as ``playtable.Env`` wrapped in
``gymnasium.wrappers.TimeLimit(max_episode_steps)`` inside Gymnasium's own ``SyncVectorEnv``
with the same autoreset mode (the tests compare them bit for bit), but all worlds step in one
Rust call (on ``threads`` threads) and every camera of every world renders in one submission.
"""

from __future__ import annotations

from typing import Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _playtable
from . import _action_space, _layout, _observation_space, instructions

__all__ = ["VectorEnv"]


class VectorEnv(gym.vector.VectorEnv):
    """``num_envs`` play tables of one scene, stepped together.

    ``seed``: world ``i`` starts from layout ``seed + i`` on the first reset without a seed, as
    ``Env(seed=seed + i)`` does; ``reset(seed=s)`` gives world ``i`` layout ``s + i`` (Gymnasium's
    rule); later resets draw from each world's generator. ``task`` (one name, or one per world)
    is rewarded with 1 and terminates its episode when done; ``max_episode_steps`` truncates
    (CALVIN's 360 by default).

    Autoreset (``autoreset_mode``, Gymnasium's modes):

    - ``"next_step"`` (default): after a step ends a world's episode, the next ``step`` resets
      that world instead of stepping it (its action is ignored) and returns the reset
      observation with reward 0 and neither flag set.
    - ``"same_step"``: the ending step resets the world at once and returns the reset
      observation; the final observation is in ``info["final_obs"]`` (with its mask
      ``info["_final_obs"]``).
    - ``"disabled"``: nothing resets by itself; call ``reset(options={"reset_mask": mask})``.

    ``info`` holds ``completed``: per world, the tasks done since its last reset (an object
    array, with ``_completed``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        scene: str = "D",
        seed: int = 0,
        render: bool = True,
        task: Union[None, str, Sequence[Optional[str]]] = None,
        max_episode_steps: int = 360,
        autoreset_mode: Union[str, AutoresetMode] = AutoresetMode.NEXT_STEP,
        threads: int = 1,
        render_mode: Optional[str] = None,
    ):
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps: expected at least 1, got {max_episode_steps}")
        self.num_envs = int(num_envs)
        self._vec = _playtable.VecWorld(self.num_envs, scene, bool(render), int(threads), int(max_episode_steps))
        self._render = bool(render)
        self._seed = int(seed)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = render_mode
        self._tasks: list = [None] * self.num_envs
        self.set_task(task)
        # A world without a renderer knows the scene_obs length and the camera shapes.
        self.single_observation_space = _observation_space(_playtable.World(scene, False), self._render)
        self.single_action_space = _action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list = [None] * self.num_envs
        self._reset_before = np.zeros(self.num_envs, dtype=bool)
        # Worlds whose episode ended, to be reset before they step again (next_step), or that
        # refuse to step (disabled).
        self._ended: list = []
        self._last_images: Optional[dict] = None

    def set_task(self, task: Union[None, str, Sequence[Optional[str]]]) -> None:
        """The task rewarded in every world (one name or ``None``), or one per world."""
        tasks = [task] * self.num_envs if task is None or isinstance(task, str) else list(task)
        if len(tasks) != self.num_envs:
            raise ValueError(f"task: expected one name or {self.num_envs} (one per world), got {len(tasks)}")
        for t in tasks:
            if t is not None:
                instructions(t)  # raises ValueError for an unknown task
        self._tasks = tasks

    def _reset_world(self, i: int, seed: Optional[int]) -> None:
        """World ``i``'s reset, by ``Env.reset``'s rule for seeds and layouts."""
        if seed is not None:
            self._rngs[i], _ = seeding.np_random(seed)
        elif not self._reset_before[i]:
            self._rngs[i], _ = seeding.np_random(self._seed + i)
        layout = _layout(seed, self._seed + i, bool(self._reset_before[i]), self._rngs[i])
        self._vec.reset_random(i, layout)
        self._reset_before[i] = True

    def _obs(self) -> dict:
        obs = {"robot_obs": self._vec.robot_obs(), "scene_obs": self._vec.scene_obs()}
        if self._render:
            images = self._vec.images()
            obs.update(images)
            self._last_images = images
        return obs

    def _info(self, completed: np.ndarray) -> dict:
        return {"completed": completed, "_completed": np.ones(self.num_envs, dtype=bool)}

    def _judge(self) -> dict:
        """The info of every world as it is: the tasks completed since its reset."""
        return self._info(self._vec.judge(self._tasks)[1])

    def reset(self, *, seed: Union[None, int, Sequence[Optional[int]]] = None, options: Optional[dict] = None):
        """Resets every world (or those of ``options["reset_mask"]``); ``seed`` is one int (world
        ``i`` gets ``seed + i``) or one per world. ``options["task"]`` sets the task."""
        options = dict(options or {})
        unknown = set(options) - {"reset_mask", "task"}
        if unknown:
            raise ValueError(f"reset options: unknown keys {sorted(unknown)}; expected reset_mask, task")
        if "task" in options:
            self.set_task(options["task"])
        if seed is None:
            seeds: list = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: expected one int or {self.num_envs} (one per world), got {len(seeds)}")
        mask = np.asarray(options.get("reset_mask", np.ones(self.num_envs, dtype=bool)), dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"reset_mask: expected {self.num_envs} booleans, got shape {mask.shape}")
        for i in np.flatnonzero(mask):
            self._reset_world(int(i), seeds[i])
        self._ended = [i for i in self._ended if not mask[i]]
        return self._obs(), self._judge()

    def step(self, actions):
        """Steps every world by its row of ``actions`` (``[N, 7]``, CALVIN's relative action)."""
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 7):
            raise ValueError(f"actions: expected shape ({self.num_envs}, 7), got {actions.shape}")
        # The binding steps, judges and counts every world in one call (rewards, terminated,
        # truncated, per world the tasks completed, the worlds whose episode ended): Python
        # work after the images costs several times what it costs alone.
        if self._ended:
            if self.autoreset_mode == AutoresetMode.DISABLED:
                raise RuntimeError(
                    f"worlds {self._ended} ended their episodes and autoreset is disabled: "
                    "reset them first with reset(options={'reset_mask': mask})"
                )
            stepped = [True] * self.num_envs
            for i in self._ended:
                self._reset_world(i, None)
                stepped[i] = False
            outcome = self._vec.step("cartesian_rel", actions, stepped, self._tasks)
        else:
            outcome = self._vec.step("cartesian_rel", actions, None, self._tasks)
        rewards, terminated, truncated, completed, ended = outcome
        info = self._info(completed)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended:
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[ended] = True
            final_obs, final_info = self._obs(), info
            for i in ended:
                self._reset_world(i, None)
            obs, info = self._obs(), self._judge()
            info["final_obs"] = _rows(final_obs, mask)
            info["_final_obs"] = mask.copy()
            final_info["_completed"] = mask.copy()
            info["final_info"] = final_info
            info["_final_info"] = mask.copy()
            ended = []
        else:
            obs = self._obs()
        self._ended = ended
        return obs, rewards, terminated, truncated, info

    def render(self):
        """Every world's static-camera image, ``[N, H, W, 3]`` (``render_mode="rgb_array"``)."""
        if self._last_images is None:
            self._last_images = self._vec.images()
        return self._last_images.get("rgb_obs", {}).get("rgb_static")


def _autoreset_mode(mode: Union[str, AutoresetMode]) -> AutoresetMode:
    """Gymnasium's mode from itself, its value ("NextStep") or its name in any case ("next_step")."""
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if str(mode) in (m.value, m.name) or str(mode).upper() == m.name:
            return m
    names = ", ".join(m.name.lower() for m in AutoresetMode)
    raise ValueError(f"autoreset_mode: expected one of {names}, got {mode!r}")


def _rows(obs: dict, mask: np.ndarray) -> np.ndarray:
    """Per world, its observation (a dict of unbatched arrays) where ``mask``, else None."""
    out = np.empty(len(mask), dtype=object)
    for i in range(len(mask)):
        out[i] = _index(obs, i) if mask[i] else None
    return out


def _index(tree, i: int):
    if isinstance(tree, dict):
        return {k: _index(v, i) for k, v in tree.items()}
    return tree[i]
