"""`USVTask`: one scene (a `SceneSpec`) for a vessel with inertia, driven through the autopilot.

A task holds what dm_control's suite tasks hold: the scene logic (`SceneCore`, here of one
environment), its ``random`` state (every scene draw and all sensor noise), ``visualize_reward``,
and the episode's ``flags`` and ``reward_terms``. Its environment
(`usv_mujoco.suite.environment.USVEnvironment`) steps it as a batch of one, through the same
compiled code as any batch: a task offers dm_control's reading hooks (``get_observation``,
``get_reward``, ``get_termination``, the specs) but no stepping hooks of its own. The action
space and its validation are here, written once for single environments and batches.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np
from dm_env import specs

from usv_mujoco.suite import constants
from usv_mujoco.suite.core import EpisodeWeather, SceneCore, Surroundings
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.outcomes import EpisodeFlags
from usv_mujoco.suite.scenes import Readings, readings, scene_spec
from usv_mujoco.vessel.coupling import as_current
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.waves import SeaState
from usv_mujoco.vessel.wind import WindField

ACTION_MODES = ("discrete", "course")
"""``discrete``: one of the five course indices (the paper's action space); ``course``: any
course over ground in radians, for planners that command the autopilot directly."""


@dataclasses.dataclass(frozen=True)
class TaskSettings:
    """What a task is made with beyond its scene and time limit (the task keyword arguments
    but ``random``, ``time_limit`` and ``environment_kwargs``), checked on construction:
    ValueError naming a bad value."""

    vessel: VesselParams | None = None
    """The vessel (None: the paper preset)."""
    current: Any = None
    """A fixed uniform current (u, v) in m/s, world frame, or None."""
    max_random_current: float = 0.0
    """Or a current drawn per episode, up to this speed (m/s)."""
    sensor_noise_std: float = 0.0
    """Standard deviation (m) of the noise on observed obstacle positions."""
    tracker: str = "none"
    """How noisy obstacle positions are tracked (``none``, ``kalman``)."""
    terminate_on_collision: bool = True
    """End an episode at its first collision."""
    action_mode: str = "discrete"
    """One of `ACTION_MODES`."""
    profile: str | Readings | None = None
    """The scenes' readings of the paper's text (a profile's name or `Readings`; None: the
    default's); held as `Readings`."""
    wind: WindField | Mapping | None = None
    """The wind each episode draws gusts of (`usv_mujoco.vessel.wind.WindField` or a mapping
    of its fields), or None; held as a `WindField`."""
    waves: SeaState | Mapping | None = None
    """The sea state each episode draws waves of (`usv_mujoco.vessel.waves.SeaState` or a
    mapping of its fields), or None; held as a `SeaState`."""

    def __post_init__(self) -> None:
        vessel = self.vessel or VesselParams.preset("paper")
        if not isinstance(vessel, VesselParams):
            raise ValueError(f"vessel must be a VesselParams, got {type(vessel).__name__}")
        if not isinstance(self.terminate_on_collision, bool | np.bool_):
            raise ValueError(f"terminate_on_collision must be True or False, got "
                             f"{self.terminate_on_collision!r}")
        max_random_current = float(self.max_random_current)
        if not (math.isfinite(max_random_current) and max_random_current >= 0):
            raise ValueError(f"max_random_current must be >= 0 (m/s), got {max_random_current}")
        for name, kind in (("wind", WindField), ("waves", SeaState)):
            object.__setattr__(self, name, _weather_setting(name, kind, getattr(self, name)))
        if self.wind is not None and vessel.windage is None:
            raise ValueError("wind needs a vessel with windage: VesselParams.windage is None")
        if self.waves is not None and vessel.pontoons is None:
            raise ValueError("waves need a vessel with pontoons: VesselParams.pontoons is None")
        if self.current is not None and max_random_current > 0:
            raise ValueError("give either a fixed current or max_random_current, not both")
        checked = {"vessel": vessel, "max_random_current": max_random_current,
                   "sensor_noise_std": float(self.sensor_noise_std),
                   "terminate_on_collision": bool(self.terminate_on_collision),
                   "action_mode": check_action_mode(self.action_mode),
                   "profile": readings(self.profile)}
        for name, value in checked.items():
            object.__setattr__(self, name, value)


def _weather_setting(name: str, kind: type, value: Any):
    """``value`` as a ``kind`` (a `WindField` or `SeaState`): None, one already, or a mapping
    of its fields (the task table's plain form); else ValueError naming it."""
    if value is None or isinstance(value, kind):
        return value
    if isinstance(value, Mapping):
        fields = {f.name for f in dataclasses.fields(kind)}
        unknown = sorted(set(value) - fields)
        if unknown:
            raise ValueError(f"{name}: unknown {kind.__name__} fields {unknown}; valid: "
                             f"{sorted(fields)}")
        return kind(**value)
    raise ValueError(f"{name} must be None, a {kind.__name__} or a mapping of its fields, got "
                     f"{value!r}")


def make_core(scene_name: str, settings: TaskSettings, envs: int) -> SceneCore:
    """The task logic of ``scene_name`` under ``settings`` for ``envs`` environments."""
    current = settings.current
    return SceneCore(
        scene_spec(scene_name, settings.profile), settings.vessel, envs,
        surroundings=Surroundings(None if current is None else as_current(current),
                                  settings.max_random_current, settings.wind, settings.waves),
        sensor_noise_std=settings.sensor_noise_std, tracker=settings.tracker,
        terminate_on_collision=settings.terminate_on_collision,
    )


def check_time_limit(time_limit) -> float:
    """``time_limit`` as a float of seconds > 0 (inf: no limit); else ValueError naming it."""
    if isinstance(time_limit, bool) or not isinstance(time_limit, numbers.Real) or not (
            time_limit > 0):  # also refuses NaN, which would silently mean no limit
        raise ValueError(f"time_limit must be a positive number of seconds (inf: no limit), "
                         f"got {time_limit!r}")
    return float(time_limit)


def check_action_mode(action_mode: str) -> str:
    """``action_mode`` if valid; else ValueError naming the valid ones."""
    if action_mode not in ACTION_MODES:
        raise ValueError(f"unknown action_mode {action_mode!r}; valid: {list(ACTION_MODES)}")
    return action_mode


def action_spec(action_mode: str) -> specs.BoundedArray:
    """The action spec of ``action_mode``."""
    if action_mode == "course":
        return specs.BoundedArray((), np.float64, -math.pi, math.pi, name="course_rad")
    return specs.DiscreteArray(len(constants.ACTION_COURSES_RAD), dtype=np.int64, name="course")


COURSES = np.asarray(constants.ACTION_COURSES_RAD)
"""Course (rad) of each discrete action."""
_FEW = 16
"""Up to this many actions, `check_courses` bounds them in Python rather than numpy."""


def check_courses(actions, action_mode: str, count: int) -> np.ndarray:
    """The commanded courses (rad) (count,) of ``count`` actions; ValueError naming what is
    accepted (integers in [0, 5), or finite angles in [-pi, pi] rad with ``"course"``)."""
    values = np.asarray(actions)
    if values.shape != (count,):
        raise ValueError(f"actions must be an array of shape ({count},), got shape "
                         f"{values.shape}")
    if action_mode == "course":
        if not np.issubdtype(values.dtype, np.number) or np.iscomplexobj(values) or not (
                np.isfinite(values).all() and (np.abs(values) <= math.pi).all()):
            raise ValueError(f"course actions must be finite angles in [-pi, pi] rad, got "
                             f"{values.tolist()}")
        return values.astype(np.float64)
    n = len(constants.ACTION_COURSES_RAD)
    if values.dtype.kind not in "iu":
        raise ValueError(f"actions must be integers in [0, {n}) (course indices), got "
                         f"dtype {values.dtype}: {values.tolist()}")
    if count <= _FEW:  # plain Python: cheaper than numpy's two reductions on a few values
        listed = values.tolist()
        low, high = min(listed), max(listed)
    else:
        low, high = values.min(), values.max()
    if low < 0 or high >= n:
        bad = values[(values < 0) | (values >= n)]
        raise ValueError(f"actions {bad.tolist()} out of range; valid actions: 0..{n - 1}")
    return COURSES[values]


REWARD_COLOURS: dict[str, tuple[float, float, float, float]] = {
    "success": (0.2, 0.8, 0.3, 1.0),
    "collision": (0.9, 0.1, 0.1, 1.0),
    "near_miss": (1.0, 0.75, 0.0, 1.0),
}
"""Hull colour (RGBA) under ``visualize_reward`` by the reward case of the step; the progress
case keeps the hull's own colour."""


class USVTask:
    """One of the paper's scenes for a vessel with inertia, driven through the autopilot."""

    def __init__(self, scene_name: str, settings: TaskSettings = TaskSettings(),
                 random=None) -> None:
        self.core = make_core(scene_name, settings, 1)
        self.action_mode = settings.action_mode
        self.scene = scene_name
        self.vessel = settings.vessel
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

    @property
    def flags(self) -> EpisodeFlags:
        """The episode's success flags and path statistics so far."""
        return self.core.episode_flags(0)

    @property
    def reward_terms(self) -> dict[str, float]:
        """The last step's reward by the case that applied."""
        return self.core.reward_terms(0)

    @property
    def weather(self) -> EpisodeWeather:
        """The wind and sea realization of the present episode, as its reset drew it (calm:
        both None); `SceneCore.episode_weather`."""
        return self.core.episode_weather(0)

    @property
    def traffic(self):
        """The obstacle traffic (`ObstacleTraffic` of one crowd), or None without obstacles."""
        return self.core.traffic if self.has_obstacles else None

    # -- dm_control's reading hooks (the physics argument is its environment's) ---------------
    def get_observation(self, physics) -> collections.OrderedDict:
        """The observation after the last step (or reset)."""
        return self.core.observation_of(0)

    def get_reward(self, physics) -> float:
        """The last step's reward."""
        return float(self.core.reward[0])

    def get_termination(self, physics) -> float | None:
        """0.0 (the discount) if the last step ended the episode, else None."""
        return 0.0 if self.core.terminal[0] else None

    def action_spec(self, physics) -> specs.BoundedArray:
        """The spec of ``action_mode``."""
        return action_spec(self.action_mode)

    def observation_spec(self, physics) -> collections.OrderedDict:
        """The scene's observation entries' specs."""
        return observation_spec(self.spec.observations)

    def hull_colour(self) -> tuple[float, float, float, float] | None:
        """The hull's colour under ``visualize_reward`` after the last step (None: its own)."""
        case = next(iter(self.reward_terms), None)  # the one case that applied
        return REWARD_COLOURS.get(case)
