"""The policy interface every method shares: Q-functions, views, policies, and acting greedily.

Every episode is played through one protocol, `EpisodePolicy`: told which episodes start in
which slots of a batch, it acts for a batch of observations and their slots
(`agents.episodes.play`). Methods implement what suits them (`Policy`: one observation;
`BatchPolicy`: a batch, stateless; `SlotPolicy`: a batch with state per slot; several networks
that act by owner), and `episode_policy` adapts each to the protocol, so no caller chooses
between call styles.

Saving and loading trained Q-policies is `agents.saved_policy`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from agents.episodes import Episode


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
class EpisodeSeeded(Protocol):
    """A stochastic policy that restarts its random stream for every scene (its seed)."""

    def seed_episode(self, seed: int) -> None: ...


@runtime_checkable
class EpisodePolicy(Protocol):
    """What the episode engine acts through (`agents.episodes.play`)."""

    def start_slots(self, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
        """Slots ``slots`` of the batch start ``episodes`` (one each)."""
        ...

    def act_slots(self, observations: Any, slots: np.ndarray) -> np.ndarray:
        """The actions (N,) for observations (a batch of N) played in slots ``slots`` (N,)."""
        ...


def episode_policy(policy: Any, by_owner: bool = False) -> EpisodePolicy:
    """``policy`` as an `EpisodePolicy`: itself if it is one; ``by_owner``: a policy of
    several networks, ``act_batch(observations, owners, [slots=])`` (`ByOwner`); one with
    ``act_batch`` acts on the batch (`Batched`); any other through one copy per slot
    (`PerSlot`)."""
    if isinstance(policy, EpisodePolicy):
        return policy
    if by_owner:
        return ByOwner(policy)
    return Batched(policy) if hasattr(policy, "act_batch") else PerSlot(policy)


class Batched:
    """A `BatchPolicy` or `SlotPolicy` as an `EpisodePolicy`: one call per step for every
    slot (a `SlotPolicy` is told the slots)."""

    def __init__(self, policy: BatchPolicy) -> None:
        self.policy = policy
        self.by_slot = isinstance(policy, SlotPolicy)

    def start_slots(self, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
        if self.by_slot:
            self.policy.start_slots(slots)

    def act_slots(self, observations: Any, slots: np.ndarray) -> np.ndarray:
        if self.by_slot:
            return self.policy.act_batch(observations, slots=slots)
        return self.policy.act_batch(observations)


class ByOwner:
    """Several networks' policy as an `EpisodePolicy`: each row acts with the network of its
    episode's owner (`agents.group.StackedGreedy`, `agents.ensemble.StackedEnsemble`)."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.by_slot = isinstance(policy, SlotPolicy)
        self.owners = np.zeros(0, dtype=np.int64)

    def start_slots(self, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
        size = int(slots.max()) + 1
        if size > len(self.owners):
            self.owners = np.concatenate([self.owners, np.zeros(size - len(self.owners),
                                                                dtype=np.int64)])
        self.owners[slots] = [episode.owner for episode in episodes]
        if self.by_slot:
            self.policy.start_slots(slots)

    def act_slots(self, observations: Any, slots: np.ndarray) -> np.ndarray:
        where = {"slots": slots} if self.by_slot else {}
        return self.policy.act_batch(observations, self.owners[slots], **where)


class PerSlot:
    """A single-observation `Policy` as an `EpisodePolicy`: one copy per slot, reset (and
    seeded, if `EpisodeSeeded`) when its slot starts an episode."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.copies: dict[int, Policy] = {}

    def start_slots(self, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
        for slot, episode in zip(slots.tolist(), episodes, strict=True):
            own = self.copies.setdefault(slot, copy.deepcopy(self.policy))
            own.reset()
            if isinstance(own, EpisodeSeeded):
                own.seed_episode(episode.seed)

    def act_slots(self, observations: Any, slots: np.ndarray) -> np.ndarray:
        return np.asarray([self.copies[slot].act(_row(observations, i))
                           for i, slot in enumerate(slots.tolist())])


def _row(observations: Any, i: int) -> Any:
    """Observation ``i`` of a batch (an array's row, or each entry's)."""
    if isinstance(observations, Mapping):
        return {key: value[i] for key, value in observations.items()}
    return observations[i]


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
