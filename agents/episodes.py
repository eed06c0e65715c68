"""The episode engine: every episode is played by `play`, one loop over a batch of environments.

A batch is dm_env-like, one environment per slot: ``num_envs`` slots, ``reset(env_ids)`` and
``step(actions, env_ids)`` returning a `dm_env.TimeStep` whose step types, rewards and
discounts are arrays over ``env_ids`` and whose observation is an array, or a mapping of arrays,
with a leading axis over them (`usv_mujoco.suite.load_batch` makes one; one environment is a
batch of one). Its arrays are new at each call (the engine keeps the latest without copying
them). Only the slots playing an episode are stepped; the others stay as they are.

Three parts say what is played, who acts and what is kept, so the loop itself is written once:

- an `EpisodePlan` gives a free slot its next `Episode` (or none: the slot stays idle), and
  ``reseed(slot, episode)`` chooses its scene before the slot is reset;
- an `agents.policy.EpisodePolicy` is told which episodes start in which slots and acts for a
  batch of observations and their slots (`agents.policy.episode_policy` adapts every policy);
- `Hooks` see each reset, each step and each episode's end: evaluation keeps the outcomes, a
  replay its frames, training learns from the transitions (`agents.training`).

A slot's episode is a function of its episode alone (its seed, the policy's state for that
slot): it does not depend on which slot plays it or on what the other slots play, as far as the
batch and policy keep their slots apart (the suite's batches and this package's policies do).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import dm_env
import numpy as np

if TYPE_CHECKING:
    from agents.policy import EpisodePolicy

_LAST = int(dm_env.StepType.LAST)


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode to play: where its scene comes from and who plays it."""

    seed: int
    """Its scene seed (for ``reseed``, and a policy that restarts its randomness per episode)."""
    owner: int = 0
    """Who plays it: the network or group member (0 where one policy plays every episode)."""
    index: int = 0
    """Its place: in the caller's list of episodes, or its owner's episode number."""


class EpisodePlan(Protocol):
    """Which episode a free slot plays next."""

    def next_episode(self, slot: int) -> Episode | None:
        """Slot ``slot``'s next episode; None: the slot plays no more (for now)."""
        ...


class Hooks:
    """What a caller sees of the episodes played: each method does nothing here."""

    def started(self, slots: np.ndarray, episodes: Sequence[Episode],
                timestep: dm_env.TimeStep) -> None:
        """Slots ``slots`` were reset for ``episodes``; ``timestep`` is their first."""

    def stepped(self, slots: np.ndarray, actions: np.ndarray,
                timestep: dm_env.TimeStep) -> None:
        """Slots ``slots`` took ``actions``; ``timestep`` is what followed (rows as ``slots``)."""

    def ended(self, slot: int, episode: Episode, steps: int) -> None:
        """Slot ``slot`` ended ``episode`` after ``steps`` steps (its environment still holds
        the episode's last state)."""

    def after_step(self, ended: np.ndarray) -> None:
        """A batch step is over and the episodes of slots ``ended`` have been seen (`ended`);
        those slots start their next episodes once this returns."""


def play(batch: Any, policy: EpisodePolicy, plan: EpisodePlan,
         hooks: Sequence[Hooks] = (),
         reseed: Callable[[int, Episode], None] | None = None) -> None:
    """Play ``plan``'s episodes on ``batch`` with ``policy`` until no slot has one; ``hooks``
    see them, in order. ``reseed(slot, episode)`` is called before each reset."""
    run = _Run(batch, policy, hooks)
    run.start(np.arange(batch.num_envs), plan, reseed)
    while run.live.any():
        ended = run.advance()
        for slot in ended:
            for hook in hooks:
                hook.ended(int(slot), run.episodes[slot], int(run.steps[slot]))
        for hook in hooks:
            hook.after_step(ended)
        if len(ended):
            run.live[ended] = False
            run.start(ended, plan, reseed)


class _Run:
    """The engine's state: each slot's episode, step count and latest observation."""

    def __init__(self, batch: Any, policy: EpisodePolicy, hooks: Sequence[Hooks]) -> None:
        self.batch, self.policy, self.hooks = batch, policy, hooks
        n = batch.num_envs
        self.live = np.zeros(n, dtype=bool)
        self.episodes: list[Episode | None] = [None] * n
        self.steps = np.zeros(n, dtype=np.int64)
        self.store: Any = None  # each slot's latest observation (entries with a leading N axis)
        self.borrowed = False  # the store is the batch's last observation itself, not a copy

    def start(self, slots: np.ndarray, plan: EpisodePlan,
              reseed: Callable[[int, Episode], None] | None) -> None:
        """Give slots ``slots`` their next episodes and reset those that have one."""
        starting = []
        for slot in map(int, slots):
            episode = plan.next_episode(slot)
            self.episodes[slot] = episode
            if episode is not None:
                if reseed is not None:
                    reseed(slot, episode)
                starting.append(slot)
        if not starting:
            return
        ids = np.asarray(starting, dtype=np.int64)
        episodes = [self.episodes[i] for i in starting]
        self.policy.start_slots(ids, episodes)
        timestep = self.batch.reset(ids)
        self._keep(ids, timestep.observation)
        self.steps[ids], self.live[ids] = 0, True
        for hook in self.hooks:
            hook.started(ids, episodes, timestep)

    def advance(self) -> np.ndarray:
        """One step of every live slot; the slots whose episodes ended."""
        live = np.flatnonzero(self.live)
        actions = np.asarray(self.policy.act_slots(self._observations(live), live))
        timestep = self.batch.step(actions, env_ids=live)
        self._keep(live, timestep.observation)
        self.steps[live] += 1
        for hook in self.hooks:
            hook.stepped(live, actions, timestep)
        return live[np.asarray(timestep.step_type) == _LAST]

    def _keep(self, ids: np.ndarray, observation: Any) -> None:
        """Keep the observation of slots ``ids`` (ascending, as every caller passes them): when
        they are every slot, the observation itself (its arrays are new, see the module's
        docstring), else their rows of the store (copied first if it was borrowed)."""
        n = self.batch.num_envs
        if len(ids) == n:
            self.store, self.borrowed = observation, True
            return
        if self.store is None:
            self.store = _map(observation, lambda v: np.zeros(
                (n, *np.shape(v)[1:]), dtype=np.asarray(v).dtype))
        elif self.borrowed:
            self.store = _map(self.store, np.array)
        self.borrowed = False
        if isinstance(observation, Mapping):
            for key, value in observation.items():
                self.store[key][ids] = value
        else:
            self.store[ids] = observation

    def _observations(self, live: np.ndarray) -> Any:
        """The live slots' observations (the whole store when every slot is live)."""
        if len(live) == len(self.live):
            return self.store
        return _map(self.store, lambda v: v[live])


def _map(observation: Any, function: Callable[[np.ndarray], np.ndarray]) -> Any:
    """``function`` of an array, or of each entry of a mapping of arrays."""
    if isinstance(observation, Mapping):
        return {key: function(value) for key, value in observation.items()}
    return function(observation)
