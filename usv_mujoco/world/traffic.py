"""Obstacle traffic: vessels that follow A* paths to their destinations and avoid each other.

Each obstacle plans an A* path over a grid spanning the arena (`usv_mujoco.world.routes`),
follows it by pure pursuit at its cruise speed, and ORCA (`usv_mujoco.world.orca`) resolves
conflicts between obstacles. Obstacles are non-cooperative with respect to the USV: they do not
see it, which is what makes the scene hard. An obstacle that reached its destination holds
position (its preferred velocity is zero) but still gives way.

`ObstacleTraffic` holds the traffic of a batch of environments (E crowds of n obstacles) and
steps them all at once; a single environment is a batch of one, and a crowd's motion does not
depend on the others in the batch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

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


ARRIVAL_TIME_S = 1.0
"""Obstacles slow down so as to reach their destination in this time once close to it (s)."""
_AT_END_M = 1e-3
"""An obstacle this close to its destination has arrived (m)."""


class ObstacleTraffic:
    """Positions, velocities and planned paths of E crowds of n obstacles (world frame, m)."""

    def __init__(self, config: TrafficConfig, envs: int, obstacles: int) -> None:
        self.config = config
        self.positions = np.zeros((envs, obstacles, 2))
        """Obstacle positions (E, n, 2) (m)."""
        self.velocities = np.zeros((envs, obstacles, 2))
        """Velocities (E, n, 2) the obstacles move at during the present step (m/s)."""
        self.ends = np.zeros((envs, obstacles, 2))
        """Destinations (E, n, 2) (m)."""
        # Waypoints component first (2, E, n, P), padded with each path's last point, so that
        # the pursuit's distances run over contiguous slots.
        self._paths = np.zeros((2, envs, obstacles, 2))
        self._lengths = np.ones((envs, obstacles), dtype=np.int64)
        self._progress = np.zeros((envs, obstacles), dtype=np.int64)
        self._rows = np.arange(envs * obstacles).reshape(envs, obstacles)
        self._radii = np.full(obstacles, config.radius_m + config.orca_safety_margin_m)
        self._max_speeds = np.full(obstacles, config.cruise_speed_m_s)

    @property
    def count(self) -> int:
        """Obstacles per crowd."""
        return self.positions.shape[1]

    def reset(self, envs: Sequence[int], starts: np.ndarray, ends: np.ndarray) -> None:
        """Start new crowds in environments ``envs``: obstacles at rest at ``starts`` (k, n, 2),
        each with an A* path to its end in ``ends`` (k, n, 2)."""
        cfg = self.config
        paths = [[astar_path(s, e, cfg.arena_half_size_m, cfg.grid_resolution_m)
                  for s, e in zip(start, end, strict=True)]
                 for start, end in zip(starts, ends, strict=True)]
        longest = max(len(p) for crowd in paths for p in crowd)
        slots = self._paths.shape[3]
        if longest + 1 > slots:  # one padding slot always stops the pursuit
            grown = np.empty((*self._paths.shape[:3], longest + 1))
            grown[..., :slots] = self._paths
            grown[..., slots:] = self._paths[..., -1:]
            self._paths = grown
        for env, crowd in zip(envs, paths, strict=True):
            for k, path in enumerate(crowd):
                self._paths[:, env, k, : len(path)] = path.T
                self._paths[:, env, k, len(path):] = path[-1][:, None]
                self._lengths[env, k] = len(path)
        self._progress[envs] = 0
        self.positions[envs] = starts
        self.velocities[envs] = 0.0
        self.ends[envs] = ends

    def preferred_velocities(self) -> np.ndarray:
        """Velocity (E, n, 2) each obstacle would take alone: pure pursuit along its path."""
        cfg = self.config
        to_end = self.ends - self.positions
        distance_to_end = np.hypot(to_end[..., 0], to_end[..., 1])
        moving = distance_to_end >= _AT_END_M
        # Advance past the waypoints within the look-ahead, from the one reached.
        px, py = self._paths
        dx = px - self.positions[:, :, 0, None]
        dy = py - self.positions[:, :, 1, None]
        dx *= dx
        dy *= dy
        dx += dy
        far = dx >= cfg.lookahead_m * cfg.lookahead_m
        slots = np.arange(px.shape[2])
        far |= slots >= self._lengths[..., None]
        far &= slots > self._progress[..., None]
        reached = np.argmax(far, axis=-1) - 1
        self._progress = np.where(moving, reached, self._progress)
        target_slot = np.minimum(self._progress + 1, self._lengths - 1)
        flat = self._rows * px.shape[2] + target_slot
        target = np.stack([px.reshape(-1)[flat], py.reshape(-1)[flat]], axis=-1)
        to_target = target - self.positions
        length = np.hypot(to_target[..., 0], to_target[..., 1])
        speed = np.minimum(cfg.cruise_speed_m_s, distance_to_end / ARRIVAL_TIME_S)
        steer = moving & (length > 1e-9)
        scale = np.where(steer, speed / np.where(steer, length, 1.0), 0.0)
        return to_target * scale[..., None]

    def step(self, time_step: float, active: np.ndarray | None = None) -> np.ndarray:
        """Choose the velocities for the next ``time_step`` seconds; returns them (E, n, 2).

        Positions are advanced too, as ORCA assumes: ``positions += velocities * time_step``.
        Crowds not ``active`` (E,) stay as they are.
        """
        cfg = self.config
        progress = self._progress
        velocities, positions = orca.step(
            self.positions, self.velocities, self._radii, self._max_speeds,
            self.preferred_velocities(), time_step, cfg.orca_time_horizon_s,
            cfg.orca_neighbor_dist_m, self.count - 1, check=False,
        )
        if active is None:
            self.velocities, self.positions = velocities, positions
        else:
            keep = ~active
            velocities[keep], positions[keep] = self.velocities[keep], self.positions[keep]
            self._progress[keep] = progress[keep]
            self.velocities, self.positions = velocities, positions
        return self.velocities
