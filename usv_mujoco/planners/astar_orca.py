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
from typing import Any

import numpy as np

from usv_mujoco.suite import constants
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
        cfg, n = self.config, 1 + len(constants.OBSTACLE_START_CENTRES_M)
        # ORCA's per-agent settings: the vessel first, then the obstacles.
        self._radii = np.full(n, constants.OBSTACLE_RADIUS_M)
        self._radii[0] = self.hull_radius_m + cfg.safety_margin_m
        self._speeds = np.full(n, constants.OBSTACLE_MAX_SPEED_M_S)
        self._speeds[0] = constants.CRUISE_SPEED_M_S
        self._horizons = np.full(n, constants.OBSTACLE_ORCA_TIME_HORIZON_S)
        self._horizons[0] = cfg.time_horizon_s
        self._shares = np.full(n, 0.5)
        self._shares[0] = 1.0

    def reset(self) -> None:
        """Stateless between episodes."""

    def act(self, observation: Any) -> float:
        """The course (rad) for one observation."""
        batch = {key: np.asarray(value)[None] for key, value in observation.items()}
        return float(self.act_batch(batch)[0])

    def act_batch(self, observations: Any) -> np.ndarray:
        """Courses (E,) (rad) for observations with a leading E axis: one A* path per vessel,
        one batched ORCA step for all."""
        own_history = np.asarray(observations["usv_positions"], dtype=float)  # (E, 3, 2)
        own = own_history[:, -1]
        goal_centres = (np.asarray(observations["goal_position"], dtype=float)
                        if "goal_position" in observations  # the paper profile's reading
                        else own + np.asarray(observations["goal_offset"], dtype=float))
        pref = np.stack([self._preferred_velocity(p, g) for p, g in zip(own, goal_centres,
                                                                        strict=True)])
        history = np.asarray(observations["obstacle_positions"], dtype=float)  # (E, n, 3, 2)
        obstacle_vel = (history[:, :, -1] - history[:, :, -2]) / constants.CONTROL_TIMESTEP_S
        own_vel = (own_history[:, -1] - own_history[:, -2]) / constants.CONTROL_TIMESTEP_S
        positions = np.concatenate([own[:, None], history[:, :, -1]], axis=1)
        velocities = np.concatenate([own_vel[:, None], obstacle_vel], axis=1)
        new_vel, _ = orca.step(
            orca.Crowds(positions, velocities, self._radii, self._speeds,
                        np.concatenate([pref[:, None], obstacle_vel], axis=1)),
            orca.OrcaSettings(constants.CONTROL_TIMESTEP_S, self._horizons,
                              self.config.neighbor_dist_m, len(self._radii) - 1,
                              responsibilities=self._shares),
            agents=(0,),
        )
        vx, vy = new_vel[:, 0].T
        still = np.hypot(vx, vy) < 1e-6
        vx, vy = np.where(still, pref[:, 0], vx), np.where(still, pref[:, 1], vy)
        return np.arctan2(vy, vx)

    def _preferred_velocity(self, own: np.ndarray, goal_centre: np.ndarray) -> np.ndarray:
        """Cruise-speed velocity towards the pure-pursuit point of the A* path to the goal."""
        half = 0.5 * np.asarray(constants.GOAL_SIZE_M)
        target = np.clip(own, goal_centre - half, goal_centre + half)  # nearest goal point
        path = astar_path(own, target, constants.ARENA_HALF_SIZE_M,
                          constants.ASTAR_GRID_RESOLUTION_M)
        aim = path[-1]
        for point in path[1:]:
            if np.linalg.norm(point - own) >= self.config.lookahead_m:
                aim = point
                break
        to_aim = aim - own
        distance = float(np.linalg.norm(to_aim))
        if distance <= 1e-9:
            return np.zeros(2)
        return to_aim / distance * constants.CRUISE_SPEED_M_S
