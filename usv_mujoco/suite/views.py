"""What learners see: a scene's observation entries as one flat, scaled float32 vector.

The package's own learners train on it, the Gymnasium environments offer it, and saved
policies name it (`VIEW_NAME`); `ObservationView.batch` reads the rows of a batch at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from usv_mujoco.suite import constants
from usv_mujoco.suite.scenes import Readings, SceneSpec, scene_spec

_POSITION_KEYS = frozenset({"usv_positions", "obstacle_positions", "goal_offset",
                            "goal_position"})


class ObservationView:
    """A scene's observation entries as one flat float32 vector for a learner.

    Positions are scaled by the arena's half size, and (``obstacles_relative``, the default
    reading) obstacle positions are taken relative to the vessel's own position at t (the
    suite observes them in the world frame, as the paper does): a collision risk then looks
    the same wherever in the arena it happens, which is what lets a small network learn
    avoidance in a few hundred episodes. Applied to a main-scene observation it extracts a
    sub-scene's view (its keys are a subset), which is how the ensemble and the voting rules
    query the sub-agents.
    """

    def __init__(self, keys: Sequence[str], obstacles_relative: bool = True) -> None:
        self.keys = tuple(keys)
        self.obstacles_relative = bool(obstacles_relative)
        self._scale = 1.0 / constants.ARENA_HALF_SIZE_M

    def __call__(self, observation: Any) -> np.ndarray:
        """The flat vector (D,) of one observation."""
        keys = {"usv_positions", *self.keys}
        return self.batch({key: np.asarray(observation[key])[None] for key in keys})[0]

    def batch(self, observations: Any) -> np.ndarray:
        """The flat vectors (E, D) of observations whose entries have a leading E axis."""
        own = np.asarray(observations["usv_positions"], dtype=np.float32)[:, -1]
        parts = []
        for key in self.keys:
            value = np.asarray(observations[key], dtype=np.float32)
            if key == "obstacle_positions" and self.obstacles_relative:
                value = value - own[:, None, None]
            if key in _POSITION_KEYS:
                value = value * self._scale
            parts.append(value.reshape(len(value), -1))
        return np.concatenate(parts, axis=1)

    def size(self, observation_spec: Any) -> int:
        """Length of the flat vector for an observation spec."""
        return int(sum(np.prod(observation_spec[key].shape) for key in self.keys))


VIEW_NAME = "usv_mujoco.suite.views.ObservationView"
"""How saved manifests name the view their network was trained on."""


def spec_view(spec: SceneSpec) -> ObservationView:
    """The learners' view of a scene."""
    return ObservationView(spec.observations, spec.obstacles_relative)


def scene_view(scene_name: str, profile: str | Readings | None = None) -> ObservationView:
    """The view of a scene (``obstacle_avoidance``, ``goal_approaching``, ``path_planning``)
    under ``profile`` (a profile's name or `Readings`; default: the default readings)."""
    return spec_view(scene_spec(scene_name, profile))
