"""Gymnasium environments for the USV suite: ``gymnasium.make("USV/PathPlanning-v0")``.

Importing this module registers one environment id per task of `usv_mujoco.suite.ALL_TASKS`:

| id                             | suite task            |
|--------------------------------|-----------------------|
| ``USV/ObstacleAvoidance-v0``   | obstacle_avoidance    |
| ``USV/GoalApproaching-v0``     | goal_approaching      |
| ``USV/PathPlanning-v0``        | path_planning         |
| ``USV/PathPlanningCurrent-v0`` | path_planning_current |
| ``USV/PathPlanningNoisy-v0``   | path_planning_noisy   |

Keyword arguments of `gymnasium.make` other than ``render_mode``, ``width`` and ``height`` are
the suite's task kwargs (``time_limit``, ``terminate_on_collision``, ``sensor_noise_std``, ...).
Needs the optional extra: ``pip install usv-mujoco[gymnasium]``.
"""

from __future__ import annotations

import math
from typing import Any

try:
    import gymnasium
    from gymnasium import error as gym_error
    from gymnasium import spaces
except ImportError as _err:  # tests/test_gym.py hides gymnasium to check this message
    raise ImportError(
        "usv_mujoco.envs.gym needs gymnasium; install it with: pip install usv-mujoco[gymnasium]"
    ) from _err

import numpy as np
from dm_control.rl import control

from usv_mujoco import suite
from usv_mujoco.envs.rendering import OffscreenRenderer
from usv_mujoco.suite import scene

DOMAIN = "usv"
CAMERA = "top"
"""The model's camera that ``rgb_array`` frames are rendered from."""


def env_id(task_name: str) -> str:
    """The Gymnasium id of a suite task: ``"path_planning"`` -> ``"USV/PathPlanning-v0"``."""
    return "USV/" + "".join(word.capitalize() for word in task_name.split("_")) + "-v0"


ENV_IDS: dict[str, str] = {
    env_id(task): task for domain, task in suite.ALL_TASKS if domain == DOMAIN
}
"""Gymnasium id -> suite task name, one per task of the ``usv`` domain."""


class USVGymEnv(gymnasium.Env[np.ndarray, int]):
    """A `usv_mujoco.suite` task as a Gymnasium environment (flat float64 observations).

    ``USVGymEnv(task_name, render_mode=None, width=480, height=480, **task_kwargs)`` wraps
    ``usv_mujoco.suite.load("usv", task_name, task_kwargs=task_kwargs)``; see
    `usv_mujoco.suite.usv` for the scenes.

    | item              | description                                                         |
    |-------------------|---------------------------------------------------------------------|
    | Action space      | ``Discrete(5)``: course 45 k degrees from east (0 east, 2 north,    |
    |                   | 4 west) at 1 m/s for one 0.2 s step; others raise ValueError        |
    | Observation space | ``Box(float64)``: the suite's observations, each key flattened (C   |
    |                   | order) in the order below; the specs' bounds (+-12 m positions, +-1 |
    |                   | heading, +-5 velocity, +-24 m goal offset); world frame, metres     |
    | Reward            | the suite's: collision -2 (OA) or -1.5, success +1.5, near miss     |
    |                   | -0.5, else progress (OA 0.3 dy - 0.015, GA 0.2 dd - 0.005, main     |
    |                   | 0.5 dd - 0.005)                                                     |
    | Terminated        | the suite ended the episode (discount 0): success, collision (with  |
    |                   | ``terminate_on_collision``, the default) or leaving the arena; also |
    |                   | when that happens on the time limit's step                          |
    | Truncated         | the time limit (``time_limit``, default 60 s = 300 steps) ended it  |
    |                   | (discount 1); ``step`` then needs a ``reset``                       |
    | Info              | ``reward_terms``: the last step's reward by case; ``flags``: the    |
    |                   | episode's success, goal_reached, collided, path_length_m, ... as    |
    |                   | plain Python values (NaN as None)                                   |
    | Render modes      | ``"rgb_array"``: (height, width, 3) uint8 from the ``top`` camera   |

    Observation layout (`observation_slices` gives it for any task):

    | key                | shape     | path_planning* | obstacle_avoidance | goal_approaching |
    |--------------------|-----------|----------------|--------------------|------------------|
    | usv_positions      | (3, 2)    | 0:6            | 0:6                | 0:6              |
    | heading            | (2,)      | 6:8            | 6:8                | 6:8              |
    | body_velocity      | (3,)      | 8:11           | 8:11               | 8:11             |
    | obstacle_positions | (3, 3, 2) | 11:29          | 11:29              | -                |
    | goal_offset        | (2,)      | 29:31          | -                  | 11:13            |

    ``usv_positions`` is (x, y) at t-2, t-1, t; ``obstacle_positions[i, j]`` is obstacle i's
    (x, y) at t-2+j, i.e. flat index 11 + 6 i + 2 j + (0 for x, 1 for y).

    ``reset(seed=s)`` reseeds the task's RandomState from ``s``: the same seed and actions give
    the same episode; unseeded resets continue the stream.
    """

    metadata: dict[str, Any] = {
        "render_modes": ["rgb_array"],
        "render_fps": round(1.0 / scene.CONTROL_TIMESTEP_S),
    }

    def __init__(
        self,
        task_name: str,
        render_mode: str | None = None,
        *,
        width: int = 480,
        height: int = 480,
        **task_kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']}"
            )
        self.task_name = task_name
        self.render_mode = render_mode
        self._env = suite.load(DOMAIN, task_name, task_kwargs=task_kwargs)
        obs_spec = self._env.observation_spec()
        self._shapes = {key: tuple(spec.shape) for key, spec in obs_spec.items()}
        self._slices: dict[str, slice] = {}
        start = 0
        for key, shape in self._shapes.items():
            size = math.prod(shape)
            self._slices[key] = slice(start, start + size)
            start += size
        specs = obs_spec.values()
        self.observation_space = spaces.Box(
            low=np.concatenate([np.broadcast_to(s.minimum, s.shape).ravel() for s in specs]),
            high=np.concatenate([np.broadcast_to(s.maximum, s.shape).ravel() for s in specs]),
            dtype=np.float64,
        )
        act_spec = self._env.action_spec()
        self.action_space = spaces.Discrete(int(act_spec.num_values), start=int(act_spec.minimum))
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
    def observation_keys(self) -> tuple[str, ...]:
        """The suite's observation keys, in the order they are concatenated."""
        return tuple(self._slices)

    def observation_slices(self) -> dict[str, slice]:
        """Key -> slice of the flat observation holding it."""
        return dict(self._slices)

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        """Key -> shape of the suite's observation entry."""
        return dict(self._shapes)

    def unflatten_observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        """The flat observation split back into the suite's keys and shapes."""
        observation = np.asarray(observation)
        return {
            key: observation[sl].reshape(self._shapes[key]) for key, sl in self._slices.items()
        }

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
            self._env.task.random.seed(int(self.np_random.integers(2**32)))
        timestep = self._env.reset()
        self._needs_reset = False
        return self._flatten(timestep.observation), self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance one 0.2 s control step with course index ``action`` (0..4)."""
        if self._needs_reset:
            raise gym_error.ResetNeeded(
                "call reset() before step(): the environment was never reset or its episode ended"
            )
        timestep = self._env.step(action)  # the suite validates the action (ValueError)
        terminated = truncated = False
        if timestep.last():
            self._needs_reset = True
            # dm_control reports the time limit (discount 1) even when the task ended on that
            # same step; the task's own termination wins.
            task_terminal = self._env.task.get_termination(self._env.physics) == 0.0
            terminated = bool(timestep.discount == 0.0 or task_terminal)
            truncated = not terminated
        reward = float(timestep.reward)
        return self._flatten(timestep.observation), reward, terminated, truncated, self._info()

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

    # -- helpers -------------------------------------------------------------------------------
    def _flatten(self, observation) -> np.ndarray:
        return np.concatenate(
            [np.asarray(observation[key], dtype=np.float64).ravel() for key in self._slices]
        )

    def _info(self) -> dict[str, Any]:
        task = self._env.task
        flags = {name: _plain(value) for name, value in task.flags.as_dict().items()}
        terms = {name: float(value) for name, value in task.reward_terms.items()}
        return {"reward_terms": terms, "flags": flags}


def _plain(value: Any) -> Any:
    """A plain Python value: numpy scalars unwrapped, NaN as None."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def register_envs() -> None:
    """Register every ``USV/...-v0`` id with Gymnasium (a no-op for ids already there)."""
    for gym_id, task in ENV_IDS.items():
        if gym_id not in gymnasium.registry:
            gymnasium.register(
                id=gym_id,
                entry_point="usv_mujoco.envs.gym:USVGymEnv",
                kwargs={"task_name": task},
                max_episode_steps=None,
            )


register_envs()

__all__ = ["CAMERA", "ENV_IDS", "USVGymEnv", "env_id", "register_envs"]
