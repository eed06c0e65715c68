"""Obstacle traffic: vessels that follow A* paths to their destinations and avoid each other.

Each obstacle plans an A* path over a grid spanning the arena (`usv_mujoco.world.routes`),
follows it by pure pursuit at its cruise speed, and ORCA (`usv_mujoco.world.orca`) resolves
conflicts between obstacles. Obstacles are non-cooperative with respect to the USV: they do not
see it, which is what makes the scene hard. An obstacle that reached its destination holds
position (its preferred velocity is zero) but still gives way.

`ObstacleTraffic` holds the traffic of a batch of environments (E crowds of n obstacles); the
compiled `move_crowd` steps one crowd (the scenes call it inside their compiled step), so a
crowd's motion does not depend on the others in the batch; it and `pursuit_velocity` are
inlined into their callers, as ORCA's functions are (`usv_mujoco.world.orca`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from usv_mujoco.world.orca import Agents, StepSettings, Workspace, new_velocity, workspace
from usv_mujoco.world.routes import astar_routes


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
RECIPROCAL = 0.5
"""The share of each avoidance an obstacle takes: half, reciprocal ORCA (RVO2's)."""


TRAFFIC = np.dtype([("radius", "f8"), ("cruise_speed", "f8"), ("lookahead", "f8"),
                    ("time_horizon", "f8"), ("neighbor_dist", "f8")])
"""A `TrafficConfig` for the kernels: ORCA radius (obstacle radius plus safety margin, m),
cruise speed (m/s), pure-pursuit look-ahead (m), ORCA time horizon (s) and neighbour distance
(m)."""


def traffic_record(config: TrafficConfig) -> np.ndarray:
    """The `TRAFFIC` record (shape (1,)) of ``config``."""
    record = np.zeros(1, TRAFFIC)
    record[0] = (config.radius_m + config.orca_safety_margin_m, config.cruise_speed_m_s,
                 config.lookahead_m, config.orca_time_horizon_s, config.orca_neighbor_dist_m)
    record.flags.writeable = False
    return record


@njit(cache=True, inline="always")
def pursuit_velocity(traffic, position, end, path, length: int, progress,
                     k: int) -> tuple[float, float]:
    """Velocity obstacle ``k`` would take alone: pure pursuit along its ``path`` (P, 2) of
    ``length`` waypoints, slowing to arrive at its ``end``; ``progress[k]`` (the last waypoint
    reached) advances past the waypoints within the look-ahead."""
    x, y = position[0], position[1]
    distance_to_end = math.hypot(end[0] - x, end[1] - y)
    if distance_to_end < _AT_END_M:
        return 0.0, 0.0  # arrived: hold position
    reach = traffic.lookahead * traffic.lookahead
    slot = progress[k] + 1
    while slot < length:
        dx, dy = path[slot, 0] - x, path[slot, 1] - y
        if dx * dx + dy * dy >= reach:
            break
        slot += 1
    progress[k] = slot - 1
    target = min(progress[k] + 1, length - 1)
    to_x, to_y = path[target, 0] - x, path[target, 1] - y
    distance = math.hypot(to_x, to_y)
    if not distance > 1e-9:
        return 0.0, 0.0
    scale = min(traffic.cruise_speed, distance_to_end / ARRIVAL_TIME_S) / distance
    return to_x * scale, to_y * scale


class CrowdScratch(NamedTuple):
    """Working arrays of `move_crowd` for crowds of n obstacles (`crowd_scratch`), made once
    per batch step rather than once per crowd."""

    preferred: np.ndarray
    """Preferred velocities (n, 2) (m/s)."""
    chosen: np.ndarray
    """ORCA's velocities (n, 2) (m/s)."""
    radii: np.ndarray
    """ORCA radii (n,) (m)."""
    speeds: np.ndarray
    """Largest speeds (n,) (m/s)."""
    orca: Workspace
    """ORCA's own `Workspace`."""


@njit(cache=True)
def crowd_scratch(traffic, n: int) -> CrowdScratch:
    """A `CrowdScratch` for crowds of ``n`` under ``traffic`` (a `TRAFFIC` record)."""
    return CrowdScratch(np.empty((n, 2)), np.empty((n, 2)), np.full(n, traffic.radius),
                        np.full(n, traffic.cruise_speed), workspace(n))


@njit(cache=True, inline="always")
def move_crowd(traffic, crowds, e: int, time_step: float, scratch: CrowdScratch) -> None:
    """One step of ``time_step`` seconds of crowd ``e`` of ``crowds`` (`CrowdArrays`): each
    obstacle's preferred velocity, ORCA among them, then positions += velocities * time_step
    (as ORCA assumes)."""
    positions, velocities = crowds.positions[e], crowds.velocities[e]
    ends, paths, lengths, progress = (crowds.ends[e], crowds.paths[e], crowds.lengths[e],
                                      crowds.progress[e])
    preferred, chosen = scratch.preferred, scratch.chosen
    n = len(positions)
    for k in range(n):
        preferred[k, 0], preferred[k, 1] = pursuit_velocity(
            traffic, positions[k], ends[k], paths[k], lengths[k], progress, k)
    crowd = Agents(positions, velocities, scratch.radii, scratch.speeds, preferred)
    settings = StepSettings(time_step, traffic.time_horizon, traffic.neighbor_dist, n - 1,
                            RECIPROCAL)
    for k in range(n):
        chosen[k, 0], chosen[k, 1] = new_velocity(crowd, k, settings, scratch.orca)
    for k in range(n):
        velocities[k, 0], velocities[k, 1] = chosen[k, 0], chosen[k, 1]
        positions[k, 0] += chosen[k, 0] * time_step
        positions[k, 1] += chosen[k, 1] * time_step


class CrowdArrays(NamedTuple):
    """The arrays of E crowds of n obstacles the kernels read and write (`ObstacleTraffic`'s,
    which documents them)."""

    positions: np.ndarray
    velocities: np.ndarray
    ends: np.ndarray
    paths: np.ndarray
    lengths: np.ndarray
    progress: np.ndarray


@njit(cache=True, error_model="numpy")
def _move_crowds(traffic, crowds, time_step, active) -> None:
    """`move_crowd` of the ``active`` crowds (numpy's error model: see `orca`)."""
    scratch = crowd_scratch(traffic, crowds.positions.shape[1])
    for e in range(len(crowds.positions)):
        if active[e]:
            move_crowd(traffic, crowds, e, time_step, scratch)


@njit(cache=True)
def _start_crowds(crowds, envs, starts, ends, inner, counts) -> None:
    """Lay each new obstacle's path (its start, its ``counts`` grid waypoints from ``inner``,
    its end, padded with the end) and put it at rest at its start, in ``crowds``
    (`CrowdArrays`)."""
    row = used = 0
    for j in range(len(envs)):
        e = envs[j]
        for k in range(starts.shape[1]):
            path, count = crowds.paths[e, k], counts[row]
            path[0] = starts[j, k]
            path[1:count + 1] = inner[used:used + count]
            path[count + 1:] = ends[j, k]
            crowds.lengths[e, k] = count + 2
            crowds.progress[e, k] = 0
            crowds.positions[e, k] = starts[j, k]
            crowds.velocities[e, k] = 0.0
            crowds.ends[e, k] = ends[j, k]
            row, used = row + 1, used + count


class ObstacleTraffic:
    """Positions, velocities and planned paths of E crowds of n obstacles (world frame, m)."""

    def __init__(self, config: TrafficConfig, envs: int, obstacles: int) -> None:
        self.config = config
        self.record = traffic_record(config)
        """The `TRAFFIC` record of ``config``."""
        self.positions = np.zeros((envs, obstacles, 2))
        """Obstacle positions (E, n, 2) (m)."""
        self.velocities = np.zeros((envs, obstacles, 2))
        """Velocities (E, n, 2) the obstacles move at during the present step (m/s)."""
        self.ends = np.zeros((envs, obstacles, 2))
        """Destinations (E, n, 2) (m)."""
        self.paths = np.zeros((envs, obstacles, 2, 2))
        """Waypoints (E, n, P, 2) of each obstacle's A* path, padded with its last point."""
        self.lengths = np.ones((envs, obstacles), dtype=np.int64)
        """Waypoints (E, n) in each path."""
        self.progress = np.zeros((envs, obstacles), dtype=np.int64)
        """The last waypoint (E, n) each obstacle reached."""

    @property
    def count(self) -> int:
        """Obstacles per crowd."""
        return self.positions.shape[1]

    def reset(self, envs: Sequence[int], starts: np.ndarray, ends: np.ndarray) -> None:
        """Start new crowds in environments ``envs``: obstacles at rest at ``starts`` (k, n, 2),
        each with an A* path to its end in ``ends`` (k, n, 2)."""
        self.start(envs, starts, ends, self.routes(starts, ends))

    def routes(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The A* waypoints between ``starts`` and ``ends`` (k, n, 2), as `astar_routes` gives
        them: all concatenated, and how many each path has (k * n,)."""
        cfg = self.config
        return astar_routes(starts.reshape(-1, 2), ends.reshape(-1, 2), cfg.arena_half_size_m,
                            cfg.grid_resolution_m)

    def fits(self, routes: tuple[np.ndarray, np.ndarray]) -> bool:
        """Whether `paths` holds ``routes`` (`routes`) as it is: `start` then replaces no
        array, so that kernels running on other environments' rows meanwhile are safe."""
        return int(routes[1].max()) + 2 <= self.paths.shape[2]

    def start(self, envs: Sequence[int], starts: np.ndarray, ends: np.ndarray,
              routes: tuple[np.ndarray, np.ndarray]) -> None:
        """`reset` with the ``routes`` (`routes`) of ``starts`` to ``ends`` already found;
        `paths` grows (a new array) when one is longer than it holds."""
        envs = np.asarray(envs, dtype=np.int64)
        inner, counts = routes
        longest = int(counts.max()) + 2
        slots = self.paths.shape[2]
        if longest > slots:
            grown = np.empty((*self.paths.shape[:2], longest, 2))
            grown[:, :, :slots] = self.paths
            grown[:, :, slots:] = self.paths[:, :, -1:]
            self.paths = grown
        _start_crowds(self.arrays(), envs, starts, ends, inner, counts)

    def step(self, time_step: float, active: np.ndarray | None = None) -> np.ndarray:
        """Move the crowds ``active`` (E,) (default all) by one step of ``time_step`` seconds;
        returns the velocities (E, n, 2) they move at. The others stay as they are."""
        active = np.ones(len(self.positions), bool) if active is None else active
        _move_crowds(self.record[0], self.arrays(), float(time_step), active)
        return self.velocities

    def arrays(self) -> CrowdArrays:
        """The crowds' arrays for the kernels (``paths`` is replaced when a longer path
        comes: take them anew after a `reset`)."""
        return CrowdArrays(self.positions, self.velocities, self.ends, self.paths,
                           self.lengths, self.progress)
