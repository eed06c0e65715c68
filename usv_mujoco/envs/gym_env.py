"""The Gymnasium environment of a suite task: the class ``gymnasium.make("USV/PathPlanning-v0")``
builds.

The ids and their registration are `usv_mujoco.envs.registration`'s, and importing
`usv_mujoco.gym` registers them; this module is the environment alone. Keyword arguments of
`gymnasium.make` other than ``render_mode``, ``width``, ``height`` and ``observation`` are the
suite's task kwargs (``vessel``, ``current``, ``sensor_noise_std``, ``terminate_on_collision``,
...; `GYM_TASK_KWARGS`). Needs the optional extra: ``pip install usv-mujoco[gymnasium]``.
"""

from __future__ import annotations

from typing import Any

# First: without gymnasium it raises the ImportError that names the extra to install.
import usv_mujoco.envs.registration  # noqa: F401

# isort: split
import gymnasium
import numpy as np
from dm_control.rl import control
from gymnasium import error as gym_error

from usv_mujoco import suite
from usv_mujoco.envs.info import single_info
from usv_mujoco.envs.rendering import OffscreenRenderer
from usv_mujoco.envs.spaces import FlatObservation, action_space
from usv_mujoco.suite import constants, usv

DOMAIN = "usv"
CAMERA = "top"
"""The model's camera that ``rgb_array`` frames are rendered from."""
GYM_TASK_KWARGS = tuple(k for k in usv.TASK_KWARGS
                        if k not in ("random", "time_limit", "environment_kwargs"))
"""The task kwargs the Gymnasium environments accept: seeds come through ``reset(seed=...)``,
the episode length through ``max_episode_steps``."""


def check_task_kwargs(task_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``task_kwargs`` if the Gymnasium environments accept them; else ValueError naming them."""
    if "time_limit" in task_kwargs:
        raise ValueError(f"time_limit={task_kwargs['time_limit']!r} is not a Gymnasium argument: "
                         f"the episode length is gymnasium.make(..., max_episode_steps=N), N "
                         f"steps of {constants.CONTROL_TIMESTEP_S} s")
    unknown = sorted(set(task_kwargs) - set(GYM_TASK_KWARGS))
    if unknown:
        raise ValueError(f"unknown task_kwargs {unknown}; valid task_kwargs: "
                         f"{list(GYM_TASK_KWARGS)} (seeds: reset(seed=...))")
    return task_kwargs


def task_seed(np_random: np.random.Generator) -> int:
    """The task RandomState's seed drawn from a freshly seeded ``np_random``: how
    ``reset(seed=s)`` seeds the scene, in the single and the vector environments alike."""
    return int(np_random.integers(2**32))


class USVGymEnv(gymnasium.Env[np.ndarray, Any]):
    """A `usv_mujoco.suite` task as a Gymnasium environment.

    ``USVGymEnv(task_name, render_mode=None, *, width=480, height=480, observation="raw",
    **task_kwargs)`` wraps ``usv_mujoco.suite.load("usv", task_name, task_kwargs=...)``
    without the suite's own time limit: `gymnasium.make` adds ``TimeLimit`` with the spec's
    ``max_episode_steps`` (the scenes' time limit in control steps).

    | item              | description                                                         |
    |-------------------|---------------------------------------------------------------------|
    | Action space      | ``Discrete(n)`` over the suite's courses (`action_space`), each     |
    |                   | held at the cruise speed for one control step; others raise         |
    |                   | ValueError. ``action_mode="course"``: ``Box(-pi, pi, (1,))``, rad   |
    | Observation space | ``observation="raw"`` (default): ``Box(float64)``, the suite's      |
    |                   | entries flattened in their order, world frame, metres, bounded by   |
    |                   | the suite's specs. ``observation="scaled"``: ``Box(float32)``, the  |
    |                   | same layout as the package's learners see it (positions scaled by   |
    |                   | the arena's half size, obstacles relative to the vessel;            |
    |                   | `usv_mujoco.envs.spaces`)                                           |
    | Reward            | the suite's (`usv_mujoco.suite.scenes.Rewards`): collision, success,|
    |                   | near miss, else progress, the first that applies                    |
    | Terminated        | the task ended the episode: success, collision (with                |
    |                   | ``terminate_on_collision``, the default) or leaving the arena       |
    | Truncated         | ``TimeLimit``: the spec's ``max_episode_steps`` steps were taken;   |
    |                   | also on that step when the task ended it too                        |
    | Info              | flat numbers, the same keys on every step (`usv_mujoco.envs.info`): |
    |                   | ``is_success`` (bool), collided, goal_reached, steps, time_s,       |
    |                   | path_length_m, min_clearance_m, ..., reward_collision, ...          |
    | Render modes      | ``"rgb_array"``: (height, width, 3) uint8 from the ``top`` camera   |

    `observation_slices` gives the flat layout of any task (raw and scaled alike). The bounds,
    the layout of every scene and the reward of every case are tables generated from the
    suite by `usv_mujoco.suite.tables` (the manual's "Scenes, tasks and rewards",
    ``docs/concepts/scenes.md``). The observation is a flat Box, so SB3's ``MlpPolicy`` fits it
    (``MultiInputPolicy`` wants a Dict space).

    ``reset(seed=s)`` reseeds the task's RandomState from ``s``: the same seed and actions give
    the same episode; unseeded resets continue the stream. The environment pickles and
    deep-copies into a twin that continues exactly as it would (the renderer is made anew).
    """

    metadata: dict[str, Any] = {
        "render_modes": ["rgb_array"],
        "render_fps": round(1.0 / constants.CONTROL_TIMESTEP_S),
    }

    def __init__(
        self,
        task_name: str,
        render_mode: str | None = None,
        *,
        width: int = 480,
        height: int = 480,
        observation: str = "raw",
        **task_kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']}"
            )
        self.task_name = task_name
        self.render_mode = render_mode
        self._env = suite.load(DOMAIN, task_name, task_kwargs=check_task_kwargs(task_kwargs),
                               environment_kwargs={"time_limit": float("inf")})
        task = self._env.task
        self._flat = FlatObservation(observation, self._env.observation_spec(), task.spec)
        self.observation_space = self._flat.space
        self.action_space = action_space(task.action_mode)
        self._width, self._height = int(width), int(height)
        visual = self._env.physics.model.vis.global_
        if not (0 < self._width <= visual.offwidth and 0 < self._height <= visual.offheight):
            raise ValueError(
                f"render size {width}x{height} must fit the model's offscreen buffer "
                f"{visual.offwidth}x{visual.offheight}"
            )
        self._renderer: OffscreenRenderer | None = None
        self._needs_reset = True

    # -- layout --------------------------------------------------------------------------------
    @property
    def observation(self) -> str:
        """The observation option: ``"raw"`` or ``"scaled"``."""
        return self._flat.kind

    @property
    def observation_keys(self) -> tuple[str, ...]:
        """The suite's observation keys, in the order they are concatenated."""
        return tuple(self._flat.slices)

    def observation_slices(self) -> dict[str, slice]:
        """Key -> slice of the flat observation holding it."""
        return dict(self._flat.slices)

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        """Key -> shape of the suite's observation entry."""
        return dict(self._flat.shapes)

    def unflatten_observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        """The flat observation split back into the suite's keys and shapes."""
        return self._flat.unflatten(observation)

    @property
    def dm_env(self) -> control.Environment:
        """The wrapped `dm_control.rl.control.Environment`."""
        return self._env

    # -- Gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; a ``seed`` reseeds the task's RandomState deterministically."""
        super().reset(seed=seed)
        if seed is not None:
            self._env.task.random.seed(task_seed(self.np_random))
        timestep = self._env.reset()
        self._needs_reset = False
        return self._flat.single(timestep.observation), self._info()

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance one 0.2 s control step with course index ``action`` (0..4)."""
        if self._needs_reset:
            raise gym_error.ResetNeeded(
                "call reset() before step(): the environment was never reset or its episode ended"
            )
        timestep = self._env.step(action)  # the suite validates the action (ValueError)
        # Without the suite's time limit only the task ends an episode (discount 0).
        terminated = timestep.last()
        self._needs_reset = terminated
        observation = self._flat.single(timestep.observation)
        return observation, float(timestep.reward), terminated, False, self._info()

    def render(self) -> np.ndarray | None:
        """An (height, width, 3) uint8 frame from the ``top`` camera (``render_mode="rgb_array"``).

        Raises RuntimeError when no OpenGL backend (EGL, OSMesa or GLFW) can be created.
        """
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' on creation"
            )
            return None
        physics = self._env.physics
        if self._renderer is None:
            self._renderer = OffscreenRenderer(
                physics.model.ptr, self._width, self._height, CAMERA
            )
        return self._renderer.render(physics.data.ptr)

    def close(self) -> None:
        """Free the renderer's GL resources; calling it twice is fine."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._needs_reset = True
        self._env.close()
        super().close()

    def __getstate__(self) -> dict[str, Any]:
        # A GL context cannot be copied; the twin makes its own on its first render().
        return {**self.__dict__, "_renderer": None}

    def _info(self) -> dict[str, Any]:
        return single_info(self._env.task.core)


__all__ = ["CAMERA", "GYM_TASK_KWARGS", "USVGymEnv"]
