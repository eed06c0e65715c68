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

from usv_mujoco.world.orca import Agents, StepSettings, Workspace, new_velocity
from usv_mujoco.world.routes import RouteArrays, RouteTable, route_table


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
def pursuit_velocity(traffic, crowds, e: int, k: int) -> tuple[float, float]:
    """Velocity obstacle ``k`` of crowd ``e`` of ``crowds`` (`CrowdArrays`) would take alone:
    pure pursuit along its path, slowing to arrive at its end; its progress (the last waypoint
    reached) advances past the waypoints within the look-ahead."""
    x, y = crowds.positions[e, k, 0], crowds.positions[e, k, 1]
    distance_to_end = math.hypot(crowds.ends[e, k, 0] - x, crowds.ends[e, k, 1] - y)
    if distance_to_end < _AT_END_M:
        return 0.0, 0.0  # arrived: hold position
    reach = traffic.lookahead * traffic.lookahead
    length = crowds.lengths[e, k]
    slot = crowds.progress[e, k] + 1
    while slot < length:
        dx, dy = crowds.paths[e, k, slot, 0] - x, crowds.paths[e, k, slot, 1] - y
        if dx * dx + dy * dy >= reach:
            break
        slot += 1
    crowds.progress[e, k] = slot - 1
    target = min(slot, length - 1)
    to_x, to_y = crowds.paths[e, k, target, 0] - x, crowds.paths[e, k, target, 1] - y
    distance = math.hypot(to_x, to_y)
    if not distance > 1e-9:
        return 0.0, 0.0
    scale = min(traffic.cruise_speed, distance_to_end / ARRIVAL_TIME_S) / distance
    return to_x * scale, to_y * scale


MAX_CROWD = 8
"""The most obstacles a crowd holds (`CROWD_SCRATCH`'s rows)."""

CROWD_SCRATCH = np.dtype([
    ("positions", "f8", (MAX_CROWD, 2)), ("velocities", "f8", (MAX_CROWD, 2)),
    ("radii", "f8", (MAX_CROWD,)), ("speeds", "f8", (MAX_CROWD,)),
    ("preferred", "f8", (MAX_CROWD, 2)), ("chosen", "f8", (MAX_CROWD, 2)),
    ("found", "i8", (MAX_CROWD,)), ("dist", "f8", (MAX_CROWD,)), ("lines", "f8", (MAX_CROWD, 4)),
    ("result", "f8", (2,))])
"""`move_crowd`'s working record: a copy of one crowd's positions and velocities (m, m/s), its
ORCA radii and largest speeds (m, m/s), pursuit's preferred velocities and ORCA's chosen ones
(m/s), and ORCA's `Workspace` (neighbours, their squared distances, lines, the new velocity).
A record, not arrays: numba counts every reference to an array with an atomic operation, but
not those to a record's nested arrays, so the crowd's step counts none."""


@njit(cache=True)
def crowd_scratch(traffic, n: int) -> np.ndarray:
    """A (1,) `CROWD_SCRATCH` for crowds of ``n`` <= `MAX_CROWD` under ``traffic`` (a
    `TRAFFIC` record), made once per batch step rather than once per crowd."""
    scratch = np.empty(1, CROWD_SCRATCH)
    for k in range(n):
        scratch[0].radii[k], scratch[0].speeds[k] = traffic.radius, traffic.cruise_speed
    return scratch


@njit(cache=True, inline="always")
def move_crowd(traffic, crowds, e: int, time_step: float, scratch) -> None:
    """One step of ``time_step`` seconds of crowd ``e`` of ``crowds`` (`CrowdArrays`): each
    obstacle's preferred velocity, ORCA among them, then positions += velocities * time_step
    (as ORCA assumes). ``scratch``: a `CROWD_SCRATCH` record, which ORCA works in."""
    n = crowds.positions.shape[1]
    for k in range(n):
        for axis in range(2):
            scratch.positions[k, axis] = crowds.positions[e, k, axis]
            scratch.velocities[k, axis] = crowds.velocities[e, k, axis]
        scratch.preferred[k, 0], scratch.preferred[k, 1] = pursuit_velocity(traffic, crowds, e,
                                                                            k)
    crowd = Agents(scratch.positions[:n], scratch.velocities[:n], scratch.radii[:n],
                   scratch.speeds[:n], scratch.preferred[:n])
    orca = Workspace(scratch.found[:n], scratch.dist[:n], scratch.lines[:n], scratch.result)
    settings = StepSettings(time_step, traffic.time_horizon, traffic.neighbor_dist, n - 1,
                            RECIPROCAL)
    for k in range(n):
        scratch.chosen[k, 0], scratch.chosen[k, 1] = new_velocity(crowd, k, settings, orca)
    for k in range(n):
        for axis in range(2):
            crowds.velocities[e, k, axis] = scratch.chosen[k, axis]
            crowds.positions[e, k, axis] += scratch.chosen[k, axis] * time_step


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
            move_crowd(traffic, crowds, e, time_step, scratch[0])


@njit(cache=True)
def start_crowds(crowds, envs, starts, ends, pairs, routes: RouteArrays) -> None:
    """Lay each new obstacle's path in ``crowds`` (`CrowdArrays`): its start, the route of its
    cell pair in ``pairs`` (k, n) from ``routes``, its end, padded with the end; and put it at
    rest at its start."""
    for j in range(len(envs)):
        e = envs[j]
        for k in range(starts.shape[1]):
            path, pair = crowds.paths[e, k], pairs[j, k]
            first, count = routes.first[pair], routes.count[pair]
            path[0] = starts[j, k]
            path[1:count + 1] = routes.points[first:first + count]
            path[count + 1:] = ends[j, k]
            crowds.lengths[e, k] = count + 2
            crowds.progress[e, k] = 0
            crowds.positions[e, k] = starts[j, k]
            crowds.velocities[e, k] = 0.0
            crowds.ends[e, k] = ends[j, k]


class ObstacleTraffic:
    """Positions, velocities and planned paths of E crowds of n obstacles (world frame, m)."""

    def __init__(self, config: TrafficConfig, envs: int, obstacles: int) -> None:
        if not 1 <= obstacles <= MAX_CROWD:
            raise ValueError(f"obstacles must be an integer in [1, {MAX_CROWD}] (MAX_CROWD), got "
                             f"{obstacles!r}")
        self.config = config
        self.record = traffic_record(config)
        """The `TRAFFIC` record of ``config``."""
        self.positions = np.zeros((envs, obstacles, 2))
        """Obstacle positions (E, n, 2) (m)."""
        self.velocities = np.zeros((envs, obstacles, 2))
        """Velocities (E, n, 2) the obstacles move at during the present step (m/s)."""
        self.ends = np.zeros((envs, obstacles, 2))
        """Destinations (E, n, 2) (m)."""
        self.paths = np.zeros((envs, obstacles, self.routes.longest, 2))
        """Waypoints (E, n, P, 2) of each obstacle's A* path, padded with its last point (P:
        the longest route's)."""
        self.lengths = np.ones((envs, obstacles), dtype=np.int64)
        """Waypoints (E, n) in each path."""
        self.progress = np.zeros((envs, obstacles), dtype=np.int64)
        """The last waypoint (E, n) each obstacle reached."""

    @property
    def routes(self) -> RouteTable:
        """The A* routes over the arena's grid: the process's `RouteTable` of it (not a copy's
        own: a pickled traffic searches again in a new process what it needs)."""
        return route_table(self.config.arena_half_size_m, self.config.grid_resolution_m)

    @property
    def count(self) -> int:
        """Obstacles per crowd."""
        return self.positions.shape[1]

    def reset(self, envs: Sequence[int], starts: np.ndarray, ends: np.ndarray) -> None:
        """Start new crowds in environments ``envs``: obstacles at rest at ``starts`` (k, n, 2),
        each with an A* path to its end in ``ends`` (k, n, 2)."""
        start_crowds(self.arrays(), np.asarray(envs, dtype=np.int64), starts, ends,
                     self.plan(starts, ends), self.routes.arrays())

    def plan(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """The route of each of ``starts`` (k, n, 2) to its end in ``ends``: its cell pair (k,
        n) in `routes` (`RouteTable.pairs`, which searches the routes not yet known)."""
        return self.routes.pairs(starts, ends)

    def step(self, time_step: float, active: np.ndarray | None = None) -> np.ndarray:
        """Move the crowds ``active`` (E,) (default all) by one step of ``time_step`` seconds;
        returns the velocities (E, n, 2) they move at. The others stay as they are."""
        active = np.ones(len(self.positions), bool) if active is None else active
        _move_crowds(self.record[0], self.arrays(), float(time_step), active)
        return self.velocities

    def arrays(self) -> CrowdArrays:
        """The crowds' arrays for the kernels."""
        return CrowdArrays(self.positions, self.velocities, self.ends, self.paths,
                           self.lengths, self.progress)
