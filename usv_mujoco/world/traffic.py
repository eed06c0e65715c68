"""Obstacle traffic: vessels that follow A* paths to their destinations and avoid each other.

Each obstacle plans an A* path over a grid spanning the arena (`usv_mujoco.world.routes`),
follows it by pure pursuit at its cruise speed, and ORCA (`usv_mujoco.world.orca`) resolves
conflicts between obstacles. Obstacles are non-cooperative with
respect to the USV: they do not see it, which is what makes the scene hard. An obstacle that
reached its destination holds position (its preferred velocity is zero) but still gives way.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from usv_mujoco.world import orca
from usv_mujoco.world.routes import astar_path


@dataclasses.dataclass(frozen=True)
class TrafficConfig:
    """How obstacles plan, move and avoid each other."""

    radius_m: float
    """Radius of each obstacle (m)."""
    cruise_speed_m_s: float
    """Preferred (and largest) speed of each obstacle (m/s)."""
    arena_half_size_m: float
    """Half side of the square arena the A* grid spans (m)."""
    grid_resolution_m: float
    """A* grid cell size (m)."""
    lookahead_m: float
    """Pure-pursuit look-ahead along the path (m)."""
    orca_time_horizon_s: float
    """ORCA time horizon among obstacles (s)."""
    orca_neighbor_dist_m: float
    """ORCA neighbour distance (m)."""
    orca_safety_margin_m: float
    """Radius added in ORCA so that discrete steps never let two obstacles touch (m)."""


_ARRIVAL_TIME_S = 1.0
"""Obstacles slow down so as to reach their destination in this time once close to it (s)."""


class ObstacleTraffic:
    """State of n obstacles: positions, velocities and their planned paths (world frame)."""

    def __init__(self, config: TrafficConfig, starts: np.ndarray, ends: np.ndarray) -> None:
        self.config = config
        starts = np.asarray(starts, dtype=float).reshape(-1, 2)
        ends = np.asarray(ends, dtype=float).reshape(-1, 2)
        if starts.shape != ends.shape:
            raise ValueError(f"starts {starts.shape} and ends {ends.shape} must match")
        self.paths = [
            astar_path(s, e, config.arena_half_size_m, config.grid_resolution_m)
            for s, e in zip(starts, ends, strict=True)
        ]
        self.ends = ends
        self.positions = starts.copy()
        self.velocities = np.zeros_like(starts)
        self._progress = [0] * len(starts)  # index of the path waypoint reached
        self._path_points = [p.tolist() for p in self.paths]
        self._end_points = ends.tolist()
        self._orca_radii = np.full(len(starts), config.radius_m + config.orca_safety_margin_m)
        self._max_speeds = np.full(len(starts), config.cruise_speed_m_s)

    @property
    def count(self) -> int:
        """Number of obstacles."""
        return len(self.positions)

    def preferred_velocities(self) -> np.ndarray:
        """Velocity (n, 2) each obstacle would take alone: pure pursuit along its path."""
        cfg = self.config
        pref = [[0.0, 0.0] for _ in range(self.count)]
        for i, (px, py) in enumerate(self.positions.tolist()):
            ex, ey = self._end_points[i]
            distance_to_end = math.hypot(ex - px, ey - py)
            if distance_to_end < 1e-3:
                continue
            path = self._path_points[i]
            k = self._progress[i]
            while k + 1 < len(path) and (
                math.hypot(path[k + 1][0] - px, path[k + 1][1] - py) < cfg.lookahead_m
            ):
                k += 1
            self._progress[i] = k
            tx, ty = path[min(k + 1, len(path) - 1)]
            length = math.hypot(tx - px, ty - py)
            speed = min(cfg.cruise_speed_m_s, distance_to_end / _ARRIVAL_TIME_S)
            if length > 1e-9:
                pref[i] = [(tx - px) / length * speed, (ty - py) / length * speed]
        return np.array(pref).reshape(-1, 2)

    def step(self, time_step: float) -> np.ndarray:
        """Choose the velocities for the next ``time_step`` seconds; returns them (n, 2).

        Positions are advanced too, as ORCA assumes: ``positions += velocities * time_step``.
        """
        if self.count == 0:
            return self.velocities
        cfg = self.config
        self.velocities, self.positions = orca.step(
            self.positions,
            self.velocities,
            self._orca_radii,
            self._max_speeds,
            self.preferred_velocities(),
            time_step,
            cfg.orca_time_horizon_s,
            cfg.orca_neighbor_dist_m,
            max(self.count - 1, 0),
            check=False,
        )
        return self.velocities
