"""Gymnasium spaces of a task, and its observation as one flat vector: raw or scaled.

``observation="raw"`` (the default) is the suite's observation as it is, each entry flattened
(C order) and concatenated in the task's key order: float64, world frame, metres, bounded by the
suite's specs. ``observation="scaled"`` is what the package's own learners train on, the scene's
`usv_mujoco.suite.views.ObservationView` (the same code): float32, positions divided by the
arena's half size (10 m), obstacle positions relative to the vessel's own position at t, same
layout. The scaled space's bounds are the view of the raw bounds: the view is linear (scaling
and differences), so each bound is the sum of what every raw entry at its bound contributes
(+-1.2 for own positions, +-2.4 for relative obstacle positions and the goal offset).
"""

from __future__ import annotations

import collections
import math

import numpy as np
from dm_env import specs
from gymnasium import spaces

from usv_mujoco.suite.scenes import SceneSpec
from usv_mujoco.suite.task import action_spec
from usv_mujoco.suite.views import spec_view

OBSERVATIONS = ("raw", "scaled")
"""The observation options of the Gymnasium environments."""


def check_observation(observation: str) -> str:
    """``observation`` if it is an option; else ValueError naming the options."""
    if observation not in OBSERVATIONS:
        raise ValueError(f"unknown observation {observation!r}; valid: {list(OBSERVATIONS)}")
    return observation


def action_space(action_mode: str) -> spaces.Space:
    """The Gymnasium space of the suite's action spec (`usv_mujoco.suite.task.action_spec`):
    ``Discrete(n)`` over the n courses, or for ``"course"`` ``Box(-pi, pi, (1,))`` (rad)."""
    spec = action_spec(action_mode)
    if isinstance(spec, specs.DiscreteArray):
        return spaces.Discrete(spec.num_values)
    return spaces.Box(float(spec.minimum), float(spec.maximum), shape=(1,), dtype=np.float64)


class FlatObservation:
    """A task's observation entries as one flat vector, of one environment or a batch."""

    def __init__(self, observation: str, observation_spec: collections.OrderedDict,
                 scene: SceneSpec) -> None:
        self.kind = check_observation(observation)
        self.shapes = {key: tuple(spec.shape) for key, spec in observation_spec.items()}
        self.slices: dict[str, slice] = {}
        start = 0
        for key, shape in self.shapes.items():
            self.slices[key] = slice(start, start + math.prod(shape))
            start += math.prod(shape)
        self._view = spec_view(scene) if self.kind == "scaled" else None
        specs = observation_spec.values()
        low = np.concatenate([np.broadcast_to(s.minimum, s.shape).ravel() for s in specs])
        high = np.concatenate([np.broadcast_to(s.maximum, s.shape).ravel() for s in specs])
        if self._view is None:
            self.space = spaces.Box(low, high, dtype=np.float64)
        else:
            if self._view.keys != tuple(self.shapes) or not np.array_equal(low, -high):
                raise ValueError(f"the scaled view needs the scene's own symmetric entries "
                                 f"{list(self._view.keys)}, got {list(self.shapes)}")
            bound = self._scaled_bound(high).astype(np.float32)
            self.space = spaces.Box(-bound, bound, dtype=np.float32)

    def _scaled_bound(self, raw_bound: np.ndarray) -> np.ndarray:
        """Bound of each scaled entry: row j of the view of diag(raw_bound) is raw entry j at
        its bound, and the view is linear."""
        corners = self.unflatten_batch(np.diag(raw_bound))
        return np.abs(self._view.batch(corners).astype(np.float64)).sum(axis=0)

    def single(self, observation) -> np.ndarray:
        """The flat vector (D,) of one observation (key -> entry)."""
        if self._view is not None:
            return self._view(observation)
        return np.concatenate([np.asarray(observation[key], dtype=np.float64).ravel()
                               for key in self.shapes])

    def batch(self, observations) -> np.ndarray:
        """The flat vectors (N, D) of N observations (key -> entries with a leading N axis);
        row i is bit for bit `single` of observation i."""
        if self._view is not None:
            return self._view.batch(observations)
        return np.concatenate([np.asarray(observations[key], dtype=np.float64).reshape(
            len(observations[key]), -1) for key in self.shapes], axis=1)

    def unflatten(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        """One flat vector split back into the keys and shapes of the task's entries."""
        flat = np.asarray(flat)
        return {key: flat[sl].reshape(self.shapes[key]) for key, sl in self.slices.items()}

    def unflatten_batch(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        """Flat vectors (N, D) split back into entries with a leading N axis."""
        flat = np.asarray(flat)
        return {key: flat[:, sl].reshape(len(flat), *self.shapes[key])
                for key, sl in self.slices.items()}
