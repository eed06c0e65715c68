"""A* + ORCA: the classical path-planning baseline of the paper's Table 4.

Each control step the planner (1) plans an A* path over the arena grid from the vessel to the
nearest point of the goal rectangle and takes a pure-pursuit point on it as its preferred
velocity at cruise speed, then (2) runs one ORCA step (`usv_mujoco.world.orca`) with the vessel
and the observed obstacles, whose velocities it estimates from their last two observed
positions and assumes they keep. The course of the vessel's new ORCA velocity is the
planner's action: a course over ground for the autopilot, in any direction (not only the five
discrete ones the learners have), on a task made with ``action_mode="course"``. The speed
stays the cruise speed, since the autopilot holds it.

Care taken so the baseline is not handicapped: the vessel's ORCA radius carries a safety
margin for its inertia and the autopilot's lag, its time horizon is longer than the
obstacles', and since the obstacles ignore the vessel it takes the whole of each avoidance
manoeuvre (ORCA responsibility 1 instead of the reciprocal 1/2). What ORCA still assumes is
that obstacles keep their velocity over the horizon, while they turn along their A* paths and
give way to each other.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from usv_mujoco.suite import scene
from usv_mujoco.world import orca
from usv_mujoco.world.routes import astar_path


@dataclasses.dataclass(frozen=True)
class AStarOrcaConfig:
    """Tuning of the A* + ORCA baseline."""

    safety_margin_m: float = 0.3
    """Added to the vessel's radius in ORCA (m)."""
    time_horizon_s: float = 4.0
    """ORCA time horizon (s)."""
    neighbor_dist_m: float = 8.0
    """Obstacles farther than this are ignored (m)."""
    lookahead_m: float = 2.0
    """Pure-pursuit look-ahead along the A* path (m)."""


class AStarOrcaPlanner:
    """Policy returning a course over ground (rad), for a task in ``action_mode="course"``."""

    def __init__(self, hull_radius_m: float, config: AStarOrcaConfig | None = None) -> None:
        self.hull_radius_m = float(hull_radius_m)
        """The vessel's collision radius (m), from its `VesselParams`."""
        self.config = config or AStarOrcaConfig()

    def reset(self) -> None:
        """Stateless between episodes."""

    def act(self, observation: Any) -> float:
        cfg = self.config
        own = np.asarray(observation["usv_positions"])[-1]
        goal_centre = own + np.asarray(observation["goal_offset"])
        half = 0.5 * np.asarray(scene.GOAL_SIZE_M)
        target = np.clip(own, goal_centre - half, goal_centre + half)  # nearest goal point
        path = astar_path(own, target, scene.ARENA_HALF_SIZE_M, scene.ASTAR_GRID_RESOLUTION_M)
        aim = path[-1]
        for point in path[1:]:
            if np.linalg.norm(point - own) >= cfg.lookahead_m:
                aim = point
                break
        to_aim = aim - own
        distance = float(np.linalg.norm(to_aim))
        pref = to_aim / distance * scene.CRUISE_SPEED_M_S if distance > 1e-9 else np.zeros(2)

        history = np.asarray(observation["obstacle_positions"])  # (n, 3, 2): t-2, t-1, t
        obstacles = history[:, -1]
        obstacle_vel = (history[:, -1] - history[:, -2]) / scene.CONTROL_TIMESTEP_S
        own_vel = (np.asarray(observation["usv_positions"])[-1]
                   - np.asarray(observation["usv_positions"])[-2]) / scene.CONTROL_TIMESTEP_S
        positions = np.vstack([own, obstacles])
        velocities = np.vstack([own_vel, obstacle_vel])
        n = len(positions)
        radii = np.full(n, scene.OBSTACLE_RADIUS_M)
        radii[0] = self.hull_radius_m + cfg.safety_margin_m
        speeds = np.full(n, scene.OBSTACLE_MAX_SPEED_M_S)
        speeds[0] = scene.CRUISE_SPEED_M_S
        horizons = np.full(n, scene.OBSTACLE_ORCA_TIME_HORIZON_S)
        horizons[0] = cfg.time_horizon_s
        shares = np.full(n, 0.5)
        shares[0] = 1.0
        new_vel, _ = orca.step(
            positions, velocities, radii, speeds, np.vstack([pref, obstacle_vel]),
            scene.CONTROL_TIMESTEP_S, horizons, cfg.neighbor_dist_m, n - 1,
            responsibilities=shares,
        )
        vx, vy = new_vel[0]
        if math.hypot(vx, vy) < 1e-6:
            vx, vy = pref
        return math.atan2(vy, vx)
