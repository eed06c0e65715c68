"""The ``usv`` domain's tasks, one entry each: the one list the suite, the Gymnasium ids and
the experiments read.

A task is a scene (`usv_mujoco.suite.scenes.SCENES`) with its tags and the task arguments it
defaults differently; adding a task is one `TaskEntry` in `TASKS` (plus a scene entry, if the
scene is new). This module imports nothing of the simulator, so the Gymnasium ids register
without MuJoCo or dm_control.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from usv_mujoco.suite import constants


@dataclasses.dataclass(frozen=True)
class TaskEntry:
    """One task of the ``usv`` domain."""

    name: str
    """Task name (``suite.load("usv", name)``; the Gymnasium id is made from it)."""
    scene: str
    """The scene it plays (a key of `usv_mujoco.suite.scenes.SCENES`)."""
    tags: tuple[str, ...]
    """dm_control suite tags (``paper``, ``beyond_paper``, ``sub_target``, ``main``,
    ``benchmarking``)."""
    summary: str
    """One line: the task factory's docstring."""
    defaults: Mapping[str, Any] = dataclasses.field(
        default_factory=lambda: MappingProxyType({}))
    """Task arguments it defaults differently from the scene's own (`usv.TASK_KWARGS`)."""


def _wind(speed: float) -> Mapping[str, Any]:
    """The variants' wind settings (`usv_mujoco.vessel.wind.WindField`'s fields)."""
    return MappingProxyType({"mean_speed": speed, "direction": constants.WEATHER_DIRECTION_RAD,
                             "gust_components": constants.WEATHER_COMPONENTS})


def _sea(jonswap: tuple[float, float, float]) -> Mapping[str, Any]:
    """The variants' sea settings (`usv_mujoco.vessel.waves.SeaState`'s fields): JONSWAP,
    MSS's cos-2s spreading with s = 1."""
    return MappingProxyType({"spectrum_type": 7, "parameters": jonswap,
                             "direction": constants.WEATHER_DIRECTION_RAD, "spreading": 1,
                             "components": constants.WEATHER_COMPONENTS})


_ENTRIES = (
    TaskEntry("obstacle_avoidance", "obstacle_avoidance", ("paper", "sub_target"),
              "The paper's dynamic obstacle avoidance sub-target scene."),
    TaskEntry("goal_approaching", "goal_approaching", ("paper", "sub_target"),
              "The paper's goal approaching sub-target scene (no obstacles)."),
    TaskEntry("path_planning", "path_planning", ("paper", "main", "benchmarking"),
              "The paper's path-planning main scene: random goal, three moving obstacles."),
    TaskEntry("path_planning_current", "path_planning", ("beyond_paper", "main", "benchmarking"),
              "The main scene in a uniform current drawn per episode (speed up to 0.3 m/s).",
              MappingProxyType({"max_random_current": constants.MAX_CURRENT_M_S})),
    TaskEntry("path_planning_noisy", "path_planning", ("beyond_paper", "main", "benchmarking"),
              "The main scene with noisy obstacle sensing (0.2 m) behind a Kalman tracker.",
              MappingProxyType({"sensor_noise_std": constants.NOISY_SENSOR_STD_M,
                                "tracker": "kalman"})),
    TaskEntry("path_planning_wind", "path_planning", ("beyond_paper", "main", "benchmarking"),
              "The main scene in a gusty beam wind (5 m/s, Beaufort 4 at the Otter's scale).",
              MappingProxyType({"wind": _wind(constants.WIND_SPEED_M_S)})),
    TaskEntry("path_planning_waves", "path_planning", ("beyond_paper", "main", "benchmarking"),
              "The main scene in beam waves of WMO sea state 2 (Hs 0.15 m, Tp 2.1 s).",
              MappingProxyType({"waves": _sea(constants.SEA_STATE_2)})),
    TaskEntry("path_planning_storm", "path_planning", ("beyond_paper", "main", "benchmarking"),
              "The main scene in a 7 m/s gusty wind and waves of WMO sea state 3 (Hs 0.375 m).",
              MappingProxyType({"wind": _wind(constants.STORM_WIND_SPEED_M_S),
                                "waves": _sea(constants.SEA_STATE_3)})),
)

TASKS: dict[str, TaskEntry] = {entry.name: entry for entry in _ENTRIES}
"""Every task of the ``usv`` domain, by name, in the suite's order."""
MAX_EPISODE_STEPS = round(constants.TIME_LIMIT_S / constants.CONTROL_TIMESTEP_S)
"""Control steps in an episode's time limit (300 of 0.2 s in 60 s)."""


def task_entry(name: str) -> TaskEntry:
    """The task called ``name``; unknown names list the valid ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; valid tasks: {list(TASKS)}") from None


def tagged(tag: str | None) -> tuple[str, ...]:
    """The tasks carrying ``tag`` (every task for None), in `TASKS` order."""
    return tuple(name for name, entry in TASKS.items() if tag is None or tag in entry.tags)
