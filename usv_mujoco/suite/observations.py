"""The scenes' observation entries: their specs (shape, bounds) and how each one is read.

Every entry is float64 in the world frame (metres, m/s, rad/s) and clipped to its spec's
bounds. A scene observes a subset of `ENTRIES`, in `SceneSpec.observations` order.
"""

from __future__ import annotations

import collections
from collections.abc import Sequence

import numpy as np
from dm_env import specs

from usv_mujoco.suite import scene

_POSITION_BOUND_M = scene.ARENA_HALF_SIZE_M + 2.0
_VELOCITY_BOUND = 5.0

ENTRIES: dict[str, tuple[tuple[int, ...], float]] = {
    "usv_positions": ((3, 2), _POSITION_BOUND_M),
    "heading": ((2,), 1.0),
    "body_velocity": ((3,), _VELOCITY_BOUND),
    "obstacle_positions": ((3, 3, 2), _POSITION_BOUND_M),
    "goal_offset": ((2,), 2.0 * _POSITION_BOUND_M),
}
"""Key -> (shape, symmetric bound) of every observation entry any scene has."""


def observation_spec(keys: Sequence[str]) -> collections.OrderedDict:
    """Bounded float64 specs of the entries ``keys``, in order."""
    spec = collections.OrderedDict()
    for key in keys:
        shape, bound = ENTRIES[key]
        spec[key] = specs.BoundedArray(shape, np.float64, -bound, bound, name=key)
    return spec


def assemble(
    keys: Sequence[str],
    own_history: np.ndarray,
    heading_rad: np.ndarray,
    body_velocity: np.ndarray,
    obstacle_history: np.ndarray,
    goal_centres: np.ndarray,
) -> dict[str, np.ndarray]:
    """The entries ``keys`` of E environments, each with a leading E axis, clipped to bounds.

    ``own_history`` (E, 3, 2) and ``obstacle_history`` (E, 3, 3, 2) hold the positions at t-2,
    t-1, t; ``heading_rad`` (E,), ``body_velocity`` (E, 3), ``goal_centres`` (E, 2).
    """
    values = {
        "usv_positions": lambda: own_history.copy(),
        "heading": lambda: np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=1),
        "body_velocity": lambda: body_velocity.copy(),
        "obstacle_positions": lambda: obstacle_history.copy(),
        "goal_offset": lambda: goal_centres - own_history[:, -1],
    }
    obs = collections.OrderedDict()
    for key in keys:
        value = values[key]()
        bound = ENTRIES[key][1]
        np.minimum(value, bound, out=value)
        obs[key] = np.maximum(value, -bound, out=value)
    return obs
