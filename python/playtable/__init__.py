"""playtable: CALVIN's play table, tasks and evaluation protocol, in-process.

The simulator, renderer and evaluator are playtable's Rust core (one implementation for the
CLI and for Python). This package adds a Gymnasium environment and the evaluator's Python
entry point::

    import playtable
    env = playtable.Env(scene="D", seed=0, render=True)
    obs, info = env.reset()
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    class MyPolicy:
        needs_images = True           # False: no cameras rendered, faster
        def reset(self): ...
        def step(self, obs, instruction):
            return [0, 0, 0, 0, 0, 0, 1]   # CALVIN's relative action, gripper open

    results = playtable.evaluate(MyPolicy(), scene="D", chains=100, out="eval")
"""

from __future__ import annotations

import json
from typing import Any, Callable, Optional, Union

import gymnasium as gym
import numpy as np

from . import _playtable
from ._playtable import World, __version__

__all__ = ["Env", "VectorEnv", "World", "evaluate", "merge", "tasks", "instructions", "explain", "__version__"]

_SYMBOLIC_KEYS = {"led", "lightbulb", "slider", "drawer", "red_block", "blue_block", "pink_block", "grasped"}


def tasks() -> list:
    """The 34 tasks: dicts with ``name``, ``category``, ``instruction``, ``variants``, ``check``."""
    return _playtable.tasks()


def instructions(task: str) -> list:
    """The eval instruction of ``task``, then its training variants."""
    return _playtable.instructions(task)


def explain(start: dict, end: dict, scene: str = "D") -> dict:
    """Every task's verdict between two states, each ``{"robot_obs": [15], "scene_obs": [24]}``.

    Returns ``{"completed": [...], "tasks": {name: {"done": bool, "reason": str}}}``, as
    ``playtable tasks explain --json``.
    """
    return _playtable.explain(
        list(map(float, start["robot_obs"])),
        list(map(float, start["scene_obs"])),
        list(map(float, end["robot_obs"])),
        list(map(float, end["scene_obs"])),
        scene,
    )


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
    shard: Optional[tuple] = None,
) -> dict:
    """Runs CALVIN's long-horizon protocol with ``policy`` and returns the ``results.json`` dict.

    ``policy`` has CALVIN's interface: ``reset()`` before each subtask and ``step(obs,
    instruction)`` returning 7 numbers (relative action), ``{"type": ..., "action": [...]}``,
    or a chunk of such actions (a list, a ``[K, 7]`` array) executed in order before ``step``
    is called again (a new subtask drops what is left). ``policy`` may also be a policy name
    as ``playtable eval --policy`` takes it (``"scripted"``, ``"onnx:model.onnx"``), run in
    Rust without Python in the loop.
    ``obs`` holds ``robot_obs``, ``scene_obs`` and, unless the policy sets ``needs_images =
    False``, ``rgb_obs`` / ``depth_obs``. With ``jobs > 1`` pass a callable (e.g. the class)
    that makes one policy per chain. ``out`` keeps ``chains.jsonl``, ``results.json`` and the
    recordings (``record``: "none", "failures", "all"); an interrupted run (Ctrl-C) keeps its
    finished chains there and the same call resumes. An exception in the policy is raised as
    ``RuntimeError`` naming the chain, subtask and step, with the original as its cause.
    ``shard=(I, N)`` runs only the chains whose index ``% N == I`` (``--shard I/N``); ``merge``
    combines the shards' ``out`` folders into the unsharded run.
    """
    return _playtable.evaluate(
        policy,
        scene=scene,
        chains=chains,
        seed=seed,
        sequences=None if sequences is None else str(sequences),
        jobs=jobs,
        record=record,
        out=None if out is None else str(out),
        max_recordings=max_recordings,
        policy_name=policy_name,
        shard=None if shard is None else (int(shard[0]), int(shard[1])),
    )


def merge(dirs: list, out: str) -> dict:
    """Combines the ``out`` folders of ``evaluate(..., shard=(I, N))`` runs into ``out``
    (``chains.jsonl`` byte-identical to the unsharded run's, ``results.json``) and returns the
    merged ``results.json`` dict, as ``playtable eval merge`` does. Refuses shards of different
    runs and incomplete sets (``ValueError``)."""
    return _playtable.merge([str(d) for d in dirs], str(out))


def _observation_space(world: World, render: bool) -> gym.spaces.Dict:
    """One world's observation space: state vectors and, when rendered, every camera."""
    spaces = gym.spaces
    obs = {
        "robot_obs": spaces.Box(-np.inf, np.inf, (15,), np.float32),
        "scene_obs": spaces.Box(-np.inf, np.inf, (len(world.scene_obs()),), np.float32),
    }
    if render:
        shapes = world.camera_shapes()
        obs["rgb_obs"] = spaces.Dict({f"rgb_{n}": spaces.Box(0, 255, (h, w, 3), np.uint8) for n, (h, w) in shapes.items()})
        obs["depth_obs"] = spaces.Dict({f"depth_{n}": spaces.Box(0.0, np.inf, (h, w), np.float32) for n, (h, w) in shapes.items()})
    return spaces.Dict(obs)


def _action_space() -> gym.spaces.Box:
    """CALVIN's relative action: 3 position, 3 orientation, gripper, each in [-1, 1]."""
    return gym.spaces.Box(-1.0, 1.0, (7,), np.float32)


def _layout(seed: Optional[int], default: int, reset_before: bool, np_random: np.random.Generator) -> int:
    """The random layout of a reset: the seed given, else the constructor's on the first reset,
    else a draw from the environment's generator (seeded by the first reset)."""
    if seed is not None:
        return int(seed)
    if not reset_before:
        return default
    return int(np_random.integers(0, 2**31 - 1))


class Env(gym.Env):
    """CALVIN's play table as a Gymnasium environment.

    Observations follow CALVIN: ``obs["rgb_obs"]["rgb_static"]`` (200x200x3 uint8),
    ``["rgb_gripper"]`` (84x84x3), ``obs["depth_obs"]["depth_static"]`` / ``["depth_gripper"]``
    (float32 metres), ``obs["robot_obs"]`` (15) and ``obs["scene_obs"]`` (24), float32.
    The action is CALVIN's relative action (7 numbers in [-1, 1]); ``step`` also takes
    ``{"type": "cartesian_abs" | "joint_rel" | "joint_abs" | "cartesian_rel", "action": [...]}``.

    ``reset(seed, options)``: ``options`` may hold ``robot_obs`` + ``scene_obs`` (CALVIN's
    vectors), ``state`` (a CALVIN symbolic state dict) and ``task`` (the task to reward).
    Without a state the robot starts neutral with a seeded random block layout. Each reset
    builds a fresh world, so a reset is bit-identical to a new environment's.
    The first reset without a seed uses the constructor's ``seed`` and seeds the generator that
    draws the layouts of later unseeded resets, so a run is reproducible from the constructor.
    Reward is 1 when the requested task (``set_task`` or ``options["task"]``) is done since the
    reset; the episode then terminates. ``info`` has ``completed`` (tasks done since the reset)
    and ``snapshot`` (contacts of blocks and robot, joints, lights).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scene: str = "D", seed: int = 0, render: bool = True, task: Optional[str] = None, render_mode: Optional[str] = None):
        super().__init__()
        self._scene = scene
        self._render = bool(render)
        self._seed = int(seed)
        self.render_mode = render_mode
        self._world = World(scene, self._render)
        self._task: Optional[str] = None
        if task is not None:
            self.set_task(task)
        self.observation_space = _observation_space(self._world, self._render)
        self.action_space = _action_space()
        self._last_images: Optional[dict] = None
        self._reset_before = False

    def set_task(self, task: Optional[str]) -> None:
        """The task whose completion is rewarded (``None``: no reward)."""
        if task is not None:
            instructions(task)  # raises ValueError for an unknown task
        self._task = task

    def _obs(self) -> dict:
        obs = {"robot_obs": self._world.robot_obs(), "scene_obs": self._world.scene_obs()}
        if self._render:
            images = self._world.images()
            obs.update(images)
            self._last_images = images
        return obs

    def _info(self, completed: list) -> dict:
        return {"completed": completed, "snapshot": json.loads(self._world.snapshot_json()), "task": self._task}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        # The first reset without a seed seeds the generator with the constructor's seed, so
        # that later unseeded resets draw reproducible layouts.
        super().reset(seed=self._seed if seed is None and not self._reset_before else seed)
        options = dict(options or {})
        unknown = set(options) - {"robot_obs", "scene_obs", "state", "task"}
        if unknown:
            raise ValueError(f"reset options: unknown keys {sorted(unknown)}; expected robot_obs + scene_obs, state, task")
        if "task" in options:
            self.set_task(options["task"])
        self._world = World(self._scene, self._render)
        if "state" in options:
            state = options["state"]
            missing = _SYMBOLIC_KEYS - set(state)
            if missing:
                raise ValueError(f"reset options: state: missing {sorted(missing)}")
            self._world.reset_state(json.dumps(state))
        elif "robot_obs" in options or "scene_obs" in options:
            if not ("robot_obs" in options and "scene_obs" in options):
                raise ValueError("reset options: give robot_obs and scene_obs together")
            self._world.reset_obs([float(x) for x in options["robot_obs"]], [float(x) for x in options["scene_obs"]])
        else:
            self._world.reset_random(_layout(seed, self._seed, self._reset_before, self.np_random))
        self._reset_before = True
        return self._obs(), self._info([])

    def step(self, action: Union[np.ndarray, list, dict]):
        if isinstance(action, dict):
            kind, values = action["type"], action["action"]
        else:
            kind, values = "cartesian_rel", action
        self._world.step(kind, [float(x) for x in np.asarray(values, dtype=np.float64).ravel()])
        completed = self._world.completed()
        reward = 1.0 if self._task is not None and self._task in completed else 0.0
        return self._obs(), reward, reward > 0, False, self._info(completed)

    def render(self):
        """The static camera's last image (``render_mode="rgb_array"``)."""
        if self._last_images is None:
            self._last_images = self._world.images()
        rgb = self._last_images.get("rgb_obs", {})
        return rgb.get("rgb_static")


from .vector import VectorEnv  # noqa: E402  (built on Env's spaces and layout rule above)
