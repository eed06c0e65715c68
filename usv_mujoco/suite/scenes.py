"""The paper's three scenes, each described once: what it observes, rewards and calls success.

A task never tests a scene's name: it reads the scene's `SceneSpec`. Adding a scene means adding
one entry to `SCENES` (and a task factory in `usv_mujoco.suite.usv`). Constants live in
`usv_mujoco.suite.constants`; the rewards are the paper's equations (6), (7) and (8).

Where the paper's text needs a reading, the reading is a switch of `Readings`, and
`scene_spec(name, readings)` is the scene under it: `READINGS["default"]` are the package's
choices (what `SCENES` holds), `READINGS["paper"]` the text as printed where it is explicit.
Each switch's values are documented on its field; the reasons for both profiles' choices are
in `usv_mujoco.experiments.methods.switches.SWITCH_READINGS` (the manual's table of profiles,
`docs/concepts/profiles.md`). `scene_record` is a scene as the compiled kernels read it.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from typing import Any

import numpy as np

from usv_mujoco.suite import constants
from usv_mujoco.vessel.native import kernel_record
from usv_mujoco.vessel.params import VesselParams


class Objective(enum.Enum):
    """What a scene's success and progress measure."""

    PASS_OBSTACLES = "pass_obstacles"
    """Get north of every obstacle without touching one (progress: metres north)."""
    REACH_GOAL = "reach_goal"
    """Touch the goal rectangle (progress: metres closer to it)."""


@dataclasses.dataclass(frozen=True)
class Rewards:
    """One scene's reward equation; the first case that applies counts."""

    collision: float
    """On the step a collision begins, or on leaving the arena."""
    progress_gain: float
    """Per metre of progress towards the objective."""
    step_cost: float
    """Subtracted from the progress reward at every step."""
    success: float = 1.5
    """On the step the objective is achieved (or, with ``bonus_on_passing``, the step the vessel
    first gets north of every obstacle)."""
    near_miss: float = -0.5
    """Centre distance within `constants.NEAR_MISS_MARGIN_M` beyond contact."""
    bonus_on_passing: bool = False
    """Pay ``success`` on passing the obstacles rather than on achieving the objective (the main
    scene's eq. (8) as printed: ``1.5 if y_t > y_i,t for all i``)."""


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """Everything that makes one scene differ from the others."""

    name: str
    """Scene name, e.g. ``"path_planning"``."""
    observations: tuple[str, ...]
    """Observation keys, in order; a sub-scene's keys are a subset of the main scene's."""
    has_obstacles: bool
    """Three obstacles cross the arena (else they are parked far outside it)."""
    has_goal: bool
    """A goal rectangle is drawn at the top (else it is placed far outside the arena)."""
    objective: Objective
    """What success and progress measure."""
    rewards: Rewards
    """The reward equation."""
    start_x_m: tuple[float, float]
    """Range of the vessel's start x."""
    start_y_m: float | tuple[float, float]
    """Range of the vessel's start y, or one number for a fixed start line (then no random
    number is drawn for it, which keeps the scenes' random streams as they are)."""
    obstacles_relative: bool = True
    """Learners see obstacle positions relative to the vessel's own position at t (the
    observation itself is in the world frame); False: as observed, in the world frame."""

    def objective_met(self, obstacles_passed, goal_reached):
        """Whether the objective is met, from the episode flags (bools or arrays of them)."""
        return obstacles_passed if self.objective is Objective.PASS_OBSTACLES else goal_reached

    def success(self, obstacles_passed, goal_reached, collided):
        """The scene's success, from the episode flags (bools or arrays of them): the objective
        met, and no collision where obstacles exist. The one place this rule is written."""
        met = np.asarray(self.objective_met(obstacles_passed, goal_reached), dtype=bool)
        hit = np.asarray(collided, dtype=bool) & self.has_obstacles
        return met & ~hit


MAIN_REWARDS = ("goal", "obstacles_passed")
"""Values of `Readings.main_reward`."""
AVOIDANCE_STARTS = ("line", "region")
"""Values of `Readings.avoidance_start`."""
OBSERVATION_READINGS = ("kinematic", "positions")
"""Values of `Readings.observations`."""


@dataclasses.dataclass(frozen=True)
class Readings:
    """How the scenes read the paper where its text needs a reading: one switch per reading
    (the table in this module's docstring; `READINGS` names the two profiles)."""

    main_reward: str = "goal"
    """When the main scene pays eq. (8)'s +1.5 (`MAIN_REWARDS`)."""
    avoidance_start: str = "line"
    """Where the obstacle scene's vessel starts (`AVOIDANCE_STARTS`)."""
    observations: str = "kinematic"
    """What every scene observes and how learners frame it (`OBSERVATION_READINGS`)."""

    def __post_init__(self) -> None:
        for field, valid in (("main_reward", MAIN_REWARDS),
                             ("avoidance_start", AVOIDANCE_STARTS),
                             ("observations", OBSERVATION_READINGS)):
            value = getattr(self, field)
            if value not in valid:
                raise ValueError(f"unknown {field} reading {value!r}; valid: {list(valid)}")


READINGS: dict[str, Readings] = {
    "default": Readings(),
    "paper": Readings(main_reward="obstacles_passed", avoidance_start="region",
                      observations="positions"),
}
"""The scenes' readings of the two profiles: the package's choices, and the paper as printed."""


def named(value: Any, table: Mapping[str, Any], kind: type, hint: str = "") -> Any:
    """``value`` as an entry of ``table`` (a profile's readings, a profile): its name, an
    entry itself (a ``kind``), or None (the ``"default"`` entry); else ValueError listing the
    names (and ``hint``)."""
    if value is None:
        return table["default"]
    if isinstance(value, kind):
        return value
    if isinstance(value, str) and value in table:
        return table[value]
    raise ValueError(f"unknown profile {value!r}; valid profiles: {list(table)}{hint}")


def readings(value: str | Readings | None) -> Readings:
    """``value`` as `Readings`: a profile's name, `Readings` themselves, or None (default)."""
    return named(value, READINGS, Readings, " (or a usv_mujoco.suite.scenes.Readings)")


def _scenes(chosen: Readings) -> dict[str, SceneSpec]:
    kinematic = chosen.observations == "kinematic"

    def keys(obstacles: bool, goal: bool) -> tuple[str, ...]:
        """Own positions (and motion), then the obstacles', then the goal's offset/position."""
        own = ("usv_positions", "heading", "body_velocity") if kinematic else ("usv_positions",)
        return (*own, *(("obstacle_positions",) if obstacles else ()),
                *(("goal_offset" if kinematic else "goal_position",) if goal else ()))

    avoidance_y = (constants.USV_START_Y_M if chosen.avoidance_start == "line"
                   else constants.AVOIDANCE_START_Y_REGION_M)
    return {
        "obstacle_avoidance": SceneSpec(
            name="obstacle_avoidance",
            observations=keys(True, False),
            has_obstacles=True,
            has_goal=False,
            objective=Objective.PASS_OBSTACLES,
            rewards=Rewards(collision=-2.0, progress_gain=0.3, step_cost=0.015),
            start_x_m=constants.USV_START_X_M,
            start_y_m=avoidance_y,
            obstacles_relative=kinematic,
        ),
        "goal_approaching": SceneSpec(
            name="goal_approaching",
            observations=keys(False, True),
            has_obstacles=False,
            has_goal=True,
            objective=Objective.REACH_GOAL,
            rewards=Rewards(collision=-1.5, progress_gain=0.2, step_cost=0.005),
            start_x_m=constants.GOAL_SCENE_START_X_M,
            start_y_m=constants.GOAL_SCENE_START_Y_M,
            obstacles_relative=kinematic,
        ),
        "path_planning": SceneSpec(
            name="path_planning",
            observations=keys(True, True),
            has_obstacles=True,
            has_goal=True,
            objective=Objective.REACH_GOAL,
            rewards=Rewards(collision=-1.5, progress_gain=0.5, step_cost=0.005,
                            bonus_on_passing=chosen.main_reward == "obstacles_passed"),
            start_x_m=constants.USV_START_X_M,
            start_y_m=constants.USV_START_Y_M,
            obstacles_relative=kinematic,
        ),
    }


SCENES: dict[str, SceneSpec] = _scenes(READINGS["default"])
"""The paper's two sub-target scenes and its main scene, under the default readings."""

SCENE_OBSERVATIONS = {name: spec.observations for name, spec in SCENES.items()}
"""Observation keys of each scene (default readings), in order."""


def scene_spec(name: str, profile: str | Readings | None = None) -> SceneSpec:
    """The scene called ``name`` under ``profile`` (a profile's name or `Readings`; default:
    the default readings); unknown names list the valid ones."""
    chosen = readings(profile)
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; valid scenes: {list(SCENES)}")
    return SCENES[name] if chosen == READINGS["default"] else _scenes(chosen)[name]


SCENE = np.dtype([
    ("has_obstacles", "b1"), ("has_goal", "b1"), ("pass_obstacles", "b1"),
    ("collision", "f8"), ("success", "f8"), ("near_miss", "f8"), ("progress_gain", "f8"),
    ("step_cost", "f8"), ("contact_distance", "f8"), ("hull_radius", "f8"),
    ("near_miss_margin", "f8"), ("arena_half_size", "f8"), ("control_timestep", "f8"),
    ("cruise_speed", "f8"), ("terminate_on_collision", "b1"), ("bonus_on_passing", "b1"),
])
"""A scene for the kernels: its `SceneSpec` (whether it has obstacles and a goal, whether its
objective is passing the obstacles, its rewards), the centre distance of a contact (hull plus
obstacle radius), the hull radius (the vessel's centre within it of the goal reaches it), the
near-miss margin, the arena's half size (m), the control step (s), the cruise speed (m/s),
whether a collision ends the episode, and whether the success reward is paid on passing the
obstacles instead (`scenes.Rewards.bonus_on_passing`)."""


def scene_record(spec: SceneSpec, vessel: VesselParams, terminate_on_collision: bool
                 ) -> np.ndarray:
    """The `SCENE` record (shape (1,)) of ``spec`` for ``vessel``."""
    rewards = spec.rewards
    return kernel_record(
        SCENE, has_obstacles=spec.has_obstacles, has_goal=spec.has_goal,
        pass_obstacles=spec.objective is Objective.PASS_OBSTACLES,
        collision=rewards.collision, success=rewards.success, near_miss=rewards.near_miss,
        progress_gain=rewards.progress_gain, step_cost=rewards.step_cost,
        contact_distance=vessel.hull_radius + constants.OBSTACLE_RADIUS_M,
        hull_radius=vessel.hull_radius, near_miss_margin=constants.NEAR_MISS_MARGIN_M,
        arena_half_size=constants.ARENA_HALF_SIZE_M,
        control_timestep=constants.CONTROL_TIMESTEP_S, cruise_speed=constants.CRUISE_SPEED_M_S,
        terminate_on_collision=terminate_on_collision,
        bonus_on_passing=rewards.bonus_on_passing)
