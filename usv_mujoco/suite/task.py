"""`USVTask`: one scene (a `SceneSpec`) for a vessel with inertia, driven through the autopilot.

The hooks follow dm_control's suite tasks: `initialize_episode` draws the scene from
``self.random`` (vessel start, goal, obstacle routes, current, sensor noise), `before_step`
turns the action into an autopilot command and moves the obstacle traffic, `after_step` updates
the episode's flags and reward, and `get_observation` reads the scene's entries. The logic is
`SceneCore`'s for one environment, the same code a batch of environments runs.

`USVTask` derives from `dm_control.rl.control.Task` and offers what `dm_control.suite.base.Task`
adds (``random``, ``visualize_reward``) itself: importing ``dm_control.suite`` loads every
dm_control domain, and with them scipy. A task pickles and deep-copies into a twin that goes on
exactly as it would (scene state, autopilot, traffic, tracks and its RandomState).
"""

from __future__ import annotations

import collections
import math
import numbers

import numpy as np
from dm_control.rl import control
from dm_env import specs

from usv_mujoco.suite import copying, scene
from usv_mujoco.suite.core import SceneCore
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.outcomes import EpisodeFlags
from usv_mujoco.suite.physics import Physics
from usv_mujoco.suite.scenes import scene_spec
from usv_mujoco.vessel.coupling import as_current
from usv_mujoco.vessel.params import VesselParams

ACTION_MODES = ("discrete", "course")
"""``discrete``: one of the five course indices (the paper's action space); ``course``: any
course over ground in radians, for planners that command the autopilot directly."""


def make_core(scene_name: str, vessel: VesselParams, envs: int, *, current=None,
              max_random_current: float = 0.0, sensor_noise_std: float = 0.0,
              tracker: str = "none", terminate_on_collision: bool = True) -> SceneCore:
    """The task logic of ``scene_name`` for ``envs`` environments; checks every argument."""
    spec = scene_spec(scene_name)
    max_random_current = float(max_random_current)
    if not (math.isfinite(max_random_current) and max_random_current >= 0):
        raise ValueError(f"max_random_current must be >= 0 (m/s), got {max_random_current}")
    if current is not None and max_random_current > 0:
        raise ValueError("give either a fixed current or max_random_current, not both")
    return SceneCore(
        spec, vessel, envs, fixed_current=None if current is None else as_current(current),
        max_random_current=max_random_current, sensor_noise_std=float(sensor_noise_std),
        tracker=tracker, terminate_on_collision=bool(terminate_on_collision),
    )


def check_action_mode(action_mode: str) -> str:
    """``action_mode`` if valid; else ValueError naming the valid ones."""
    if action_mode not in ACTION_MODES:
        raise ValueError(f"unknown action_mode {action_mode!r}; valid: {list(ACTION_MODES)}")
    return action_mode


def action_spec(action_mode: str) -> specs.BoundedArray:
    """The action spec of ``action_mode``."""
    if action_mode == "course":
        return specs.BoundedArray((), np.float64, -math.pi, math.pi, name="course_rad")
    return specs.DiscreteArray(len(scene.ACTION_COURSES_RAD), dtype=np.int64, name="course")


COURSES = np.asarray(scene.ACTION_COURSES_RAD)
"""Course (rad) of each discrete action."""

REWARD_COLOURS: dict[str, tuple[float, float, float, float]] = {
    "success": (0.2, 0.8, 0.3, 1.0),
    "collision": (0.9, 0.1, 0.1, 1.0),
    "near_miss": (1.0, 0.75, 0.0, 1.0),
}
"""Hull colour (RGBA) under ``visualize_reward`` by the reward case of the step; the progress
case keeps the hull's own colour."""


class USVTask(control.Task):
    """One of the paper's scenes for a vessel with inertia, driven through the autopilot."""

    def __init__(
        self,
        scene_name: str,
        vessel: VesselParams,
        current=None,
        max_random_current: float = 0.0,
        sensor_noise_std: float = 0.0,
        tracker: str = "none",
        terminate_on_collision: bool = True,
        action_mode: str = "discrete",
        random=None,
    ) -> None:
        self.core = make_core(
            scene_name, vessel, 1, current=current, max_random_current=max_random_current,
            sensor_noise_std=sensor_noise_std, tracker=tracker,
            terminate_on_collision=terminate_on_collision,
        )
        self.action_mode = check_action_mode(action_mode)
        self.scene = scene_name
        self.vessel = vessel
        self.spec = self.core.spec
        self.has_obstacles = self.spec.has_obstacles
        self.has_goal = self.spec.has_goal
        self._random = (random if isinstance(random, np.random.RandomState)
                        else np.random.RandomState(random))
        self._visualize_reward = False

    @property
    def random(self) -> np.random.RandomState:
        """The task's RandomState: every scene draw and all sensor noise."""
        return self._random

    @property
    def visualize_reward(self) -> bool:
        """Whether rendered frames colour the hull by the step's reward case (`REWARD_COLOURS`);
        set it (True or False) before an episode, as `usv_mujoco.suite.load` does."""
        return self._visualize_reward

    @visualize_reward.setter
    def visualize_reward(self, value: bool) -> None:
        if not isinstance(value, bool):
            raise ValueError(f"visualize_reward must be True or False, got {value!r}")
        self._visualize_reward = value

    def __getstate__(self) -> bytes:
        return copying.dumps(self.__dict__)

    def __setstate__(self, state: bytes) -> None:
        self.__dict__.update(copying.loads(state))

    @property
    def flags(self) -> EpisodeFlags:
        """The episode's success flags and path statistics so far."""
        return self.core.episode_flags(0)

    @property
    def reward_terms(self) -> dict[str, float]:
        """The last step's reward by the case that applied."""
        return self.core.reward_terms(0)

    @property
    def traffic(self):
        """The obstacle traffic (`ObstacleTraffic` of one crowd), or None without obstacles."""
        return self.core.traffic

    @property
    def last_course_rad(self) -> float:
        """Course (rad) commanded at the last step."""
        return float(self.core.courses[0])

    def initialize_episode(self, physics: Physics) -> None:
        self.core.reset([0], [self.random], physics)
        if self._visualize_reward:
            physics.set_hull_rgba(None)

    def before_step(self, action, physics: Physics) -> None:
        if self.action_mode == "course":
            course = validate_course(action)
        else:
            course = scene.ACTION_COURSES_RAD[validate_action(action)]
        self.core.before_step(np.array([course]), physics)

    def after_step(self, physics: Physics) -> None:
        self.core.after_step(physics, [self.random])
        if self._visualize_reward:
            case = next(iter(self.reward_terms), None)  # the one case that applied
            physics.set_hull_rgba(REWARD_COLOURS.get(case))

    def get_reward(self, physics: Physics) -> float:
        return float(self.core.reward[0])

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self.core.terminal[0] else None

    def observation_spec(self, physics: Physics) -> collections.OrderedDict:
        return observation_spec(self.spec.observations)

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        return action_spec(self.action_mode)

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        return collections.OrderedDict(
            (key, value[0]) for key, value in self.core.observation().items())


def validate_action(action) -> int:
    """The action as an int in [0, 5); anything else raises ValueError naming it."""
    n = len(scene.ACTION_COURSES_RAD)
    value = action
    if isinstance(value, np.ndarray):
        if value.shape not in ((), (1,)):
            raise ValueError(f"action must be a scalar integer in [0, {n}), got shape "
                             f"{value.shape}")
        value = value.reshape(()).item() if np.issubdtype(value.dtype, np.integer) else value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"action must be an integer in [0, {n}) (course index), got {action!r}")
    if not 0 <= int(value) < n:
        raise ValueError(f"action {int(value)} out of range; valid actions: 0..{n - 1}")
    return int(value)


def validate_course(action) -> float:
    """A course action in radians, finite and within [-pi, pi]; else ValueError naming it."""
    value = np.asarray(action)
    if value.shape not in ((), (1,)) or not np.issubdtype(value.dtype, np.number):
        raise ValueError(f"course action must be one number in radians, got {action!r}")
    course = float(value.reshape(()))
    if not (math.isfinite(course) and -math.pi <= course <= math.pi):
        raise ValueError(f"course action must be a finite angle in [-pi, pi] rad, got {action!r}")
    return course
