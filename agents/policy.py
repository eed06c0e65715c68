"""The policy interface every method shares: Q-functions, views, policies, and acting greedily.

Saving and loading trained Q-policies is `agents.saved_policy`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class QFunction(Protocol):
    """Anything that scores the discrete actions of a flat observation (D,) or a batch (E, D),
    a row's scores not depending on the other rows."""

    def q_values(self, obs: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Policy(Protocol):
    """What every policy implements: act on one observation; reset between episodes."""

    def act(self, observation: Any) -> int: ...

    def reset(self) -> None: ...


@runtime_checkable
class BatchPolicy(Protocol):
    """A stateless policy that also acts on a batch of observations in one call: row i of
    ``act_batch`` is ``act`` of observation i."""

    def act(self, observation: Any) -> int: ...

    def act_batch(self, observations: Any) -> np.ndarray: ...

    def reset(self) -> None: ...


@runtime_checkable
class SlotPolicy(Protocol):
    """A batched policy with state per environment of a batch (a slot, e.g. the ensemble's
    time in control): told when slots start episodes, and which slot each row of a batch is
    (``act_batch(observations, ..., slots=)``)."""

    def start_slots(self, slots: np.ndarray) -> None: ...


@runtime_checkable
class View(Protocol):
    """What a learner sees of an observation: a flat float32 vector (D,), or (E, D) rows for a
    batch of observations (the environment's batch layout, e.g. entries with a leading E axis)."""

    def __call__(self, observation: Any) -> np.ndarray: ...

    def batch(self, observations: Any) -> np.ndarray: ...


class FlatView:
    """An array, or a mapping of arrays concatenated in iteration order, as flat float32: (D,)
    for one observation, (E, D) rows for a batch (entries with a leading E axis)."""

    def __call__(self, observation: Any) -> np.ndarray:
        if isinstance(observation, Mapping):
            return np.concatenate([self(value) for value in observation.values()])
        return np.asarray(observation, dtype=np.float32).reshape(-1)

    def batch(self, observations: Any) -> np.ndarray:
        if isinstance(observations, Mapping):
            return np.concatenate([self.batch(value) for value in observations.values()], axis=1)
        values = np.asarray(observations, dtype=np.float32)
        return values.reshape(len(values), -1)


class GreedyQPolicy:
    """Act greedily (ties to the lowest action) on ``q_function(view(observation))``."""

    def __init__(self, q_function: QFunction, view: View | None = None) -> None:
        self.q_function = q_function
        self.view = view or FlatView()

    def act(self, observation: Any) -> int:
        return int(np.argmax(self.q_function.q_values(self.view(observation))))

    def act_batch(self, observations: Any, members: np.ndarray | None = None) -> np.ndarray:
        """Greedy actions (E,) of a batch of observations; with ``members`` the Q-function is
        stacked networks (`agents.networks.StackedQNetworks`) and row i acts with network
        ``members[i]``."""
        rows = self.view.batch(observations)
        q = (self.q_function.q_values(rows) if members is None
             else self.q_function.q_values(rows, members))
        return np.argmax(q, axis=1)

    def reset(self) -> None:
        """Stateless: nothing to reset."""
