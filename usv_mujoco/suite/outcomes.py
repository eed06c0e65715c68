"""Episode outcomes: what happened so far in an episode, and its success."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from usv_mujoco.suite.scenes import SCENES


@dataclasses.dataclass
class EpisodeFlags:
    """What happened so far in the episode: success flags and path statistics."""

    scene: str
    """Name of the scene (a key of `usv_mujoco.suite.scenes.SCENES`)."""
    collided: bool = False
    """The vessel touched an obstacle (or left the arena) at some step."""
    left_arena: bool = False
    """The vessel left the arena."""
    goal_reached: bool = False
    """The vessel touched the goal rectangle."""
    obstacles_passed: bool = False
    """The vessel got above every obstacle's y before any collision (avoidance success)."""
    path_length_m: float = 0.0
    """Distance the vessel travelled over ground."""
    steps: int = 0
    """Control steps taken."""
    time_s: float = 0.0
    """Episode time elapsed (s)."""
    time_to_goal_s: float = math.nan
    """Time at which the goal was reached (NaN if not reached)."""
    min_clearance_m: float = math.inf
    """Smallest surface-to-surface distance to any obstacle (negative: overlap)."""

    @property
    def objective_met(self) -> bool:
        """The scene's objective: obstacles passed, or goal reached."""
        return bool(SCENES[self.scene].objective_met(self.obstacles_passed, self.goal_reached))

    @property
    def success(self) -> bool:
        """The scene's own success: avoidance, goal, or goal without collision."""
        return bool(SCENES[self.scene].success(self.obstacles_passed, self.goal_reached,
                                               self.collided))

    @property
    def path_planning_success(self) -> bool:
        """Goal reached with no collision."""
        return self.goal_reached and not self.collided

    def as_dict(self) -> dict[str, Any]:
        """Every field as a plain Python value, plus ``success`` and ``path_planning_success``."""
        out = dataclasses.asdict(self)
        out["success"] = bool(self.success)
        out["path_planning_success"] = bool(self.path_planning_success)
        return out
