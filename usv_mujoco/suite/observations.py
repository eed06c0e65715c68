"""The scenes' observation entries: their specs (shape, bounds) and how each one is written.

Every entry is float64 in the world frame (metres, m/s, rad/s) and clipped to its spec's
bounds. A scene observes a subset of `ENTRIES`, in `SceneSpec.observations` order; the compiled
step writes every entry of every environment (`observe`) into an `OBSERVATION` record.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Sequence

import numpy as np
from dm_env import specs
from numba import njit

from usv_mujoco.suite import constants

_POSITION_BOUND_M = constants.ARENA_HALF_SIZE_M + 2.0
_VELOCITY_BOUND = 5.0

ENTRIES: dict[str, tuple[tuple[int, ...], float]] = {
    "usv_positions": ((3, 2), _POSITION_BOUND_M),
    "heading": ((2,), 1.0),
    "body_velocity": ((3,), _VELOCITY_BOUND),
    "obstacle_positions": ((3, 3, 2), _POSITION_BOUND_M),
    "goal_offset": ((2,), 2.0 * _POSITION_BOUND_M),
    "goal_position": ((2,), _POSITION_BOUND_M),
}
"""Key -> (shape, symmetric bound) of every observation entry any scene has."""


def observation_spec(keys: Sequence[str]) -> collections.OrderedDict:
    """Bounded float64 specs of the entries ``keys``, in order."""
    spec = collections.OrderedDict()
    for key in keys:
        shape, bound = ENTRIES[key]
        spec[key] = specs.BoundedArray(shape, np.float64, -bound, bound, name=key)
    return spec


OBSERVATION = np.dtype([(key, "f8", shape) for key, (shape, _) in ENTRIES.items()])
"""Every entry of one environment's observation, for the kernels that write them."""


@njit(cache=True)
def _clip(value: float, bound: float) -> float:
    return min(max(value, -bound), bound)


@njit(cache=True)
def observe(own_history, heading_rad: float, body_velocity, obstacle_history, goal_centre,
            out) -> None:
    """Write one environment's entries, clipped to their bounds, into ``out`` (an
    `OBSERVATION` record): own (x, y) (3, 2) and sensed obstacle (x, y) (n, 3, 2) at t-2, t-1,
    t, heading (rad), body velocity (u, v, r), and the goal's centre (m) and its offset from own
    position at t."""
    for t in range(3):
        for axis in range(2):
            out.usv_positions[t, axis] = _clip(own_history[t, axis], _POSITION_BOUND_M)
            for k in range(obstacle_history.shape[0]):
                out.obstacle_positions[k, t, axis] = _clip(obstacle_history[k, t, axis],
                                                           _POSITION_BOUND_M)
        out.body_velocity[t] = _clip(body_velocity[t], _VELOCITY_BOUND)
    out.heading[0], out.heading[1] = math.cos(heading_rad), math.sin(heading_rad)
    for axis in range(2):
        out.goal_offset[axis] = _clip(goal_centre[axis] - own_history[2, axis],
                                      2.0 * _POSITION_BOUND_M)
        out.goal_position[axis] = _clip(goal_centre[axis], _POSITION_BOUND_M)
