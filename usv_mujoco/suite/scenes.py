"""The paper's three scenes, each described once: what it observes, rewards and calls success.

A task never tests a scene's name: it reads the scene's `SceneSpec`. Adding a scene means adding
one entry to `SCENES` (and a task factory in `usv_mujoco.suite.usv`). Constants live in
`usv_mujoco.suite.scene`; the rewards are the paper's equations (6), (7) and (8).
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from usv_mujoco.suite import scene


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
    """On the step the objective is achieved."""
    near_miss: float = -0.5
    """Centre distance within `scene.NEAR_MISS_MARGIN_M` beyond contact."""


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

    def objective_met(self, obstacles_passed, goal_reached):
        """Whether the objective is met, from the episode flags (bools or arrays of them)."""
        return obstacles_passed if self.objective is Objective.PASS_OBSTACLES else goal_reached

    def success(self, obstacles_passed, goal_reached, collided):
        """The scene's success, from the episode flags (bools or arrays of them): the objective
        met, and no collision where obstacles exist. The one place this rule is written."""
        met = np.asarray(self.objective_met(obstacles_passed, goal_reached), dtype=bool)
        hit = np.asarray(collided, dtype=bool) & self.has_obstacles
        return met & ~hit


_OWN = ("usv_positions", "heading", "body_velocity")

SCENES: dict[str, SceneSpec] = {
    "obstacle_avoidance": SceneSpec(
        name="obstacle_avoidance",
        observations=(*_OWN, "obstacle_positions"),
        has_obstacles=True,
        has_goal=False,
        objective=Objective.PASS_OBSTACLES,
        rewards=Rewards(collision=-2.0, progress_gain=0.3, step_cost=0.015),
        start_x_m=scene.USV_START_X_M,
        start_y_m=scene.USV_START_Y_M,
    ),
    "goal_approaching": SceneSpec(
        name="goal_approaching",
        observations=(*_OWN, "goal_offset"),
        has_obstacles=False,
        has_goal=True,
        objective=Objective.REACH_GOAL,
        rewards=Rewards(collision=-1.5, progress_gain=0.2, step_cost=0.005),
        start_x_m=scene.GOAL_SCENE_START_X_M,
        start_y_m=scene.GOAL_SCENE_START_Y_M,
    ),
    "path_planning": SceneSpec(
        name="path_planning",
        observations=(*_OWN, "obstacle_positions", "goal_offset"),
        has_obstacles=True,
        has_goal=True,
        objective=Objective.REACH_GOAL,
        rewards=Rewards(collision=-1.5, progress_gain=0.5, step_cost=0.005),
        start_x_m=scene.USV_START_X_M,
        start_y_m=scene.USV_START_Y_M,
    ),
}
"""The paper's two sub-target scenes and its main scene."""

SCENE_OBSERVATIONS = {name: spec.observations for name, spec in SCENES.items()}
"""Observation keys of each scene, in order."""


def scene_spec(name: str) -> SceneSpec:
    """The scene called ``name``; unknown names list the valid ones."""
    try:
        return SCENES[name]
    except KeyError:
        raise ValueError(f"unknown scene {name!r}; valid scenes: {list(SCENES)}") from None
