"""Playing episodes: the scene seeds, the environments methods act in, and the rollout loop.

Three seed streams keep the scenes apart: training episode k of a run seeded S meets the scene
`agents.training.episode_seed` (S, k) draws, validation episode k `validation_seed` (S, k), and
evaluation episode k `evaluation_seed` (S, k). Validation and evaluation scenes are therefore
held out from training, and from each other.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import dm_env
import numpy as np

from agents.policy import SlotPolicy
from usv_mujoco import suite
from usv_mujoco.suite.batch import check_seed as check_seed  # the one seed rule, re-exported


def evaluation_seed(seed: int, episode: int) -> int:
    """Scene seed of evaluation episode ``episode`` of an evaluation seeded ``seed``."""
    return int(np.random.SeedSequence([seed, 0xE7A1, episode]).generate_state(1)[0])


def validation_seed(seed: int, episode: int) -> int:
    """Scene seed of validation episode ``episode`` of a training run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, 0x5EED, episode]).generate_state(1)[0])


def make_env(task: str, seed: int = 0, action_mode: str = "discrete", **task_kwargs: Any):
    """A suite environment of the usv domain."""
    kwargs = {"random": seed, **task_kwargs}
    if action_mode != "discrete":
        kwargs["action_mode"] = action_mode
    return suite.load("usv", task, task_kwargs=kwargs)


def make_batch(task: str, num_envs: int, action_mode: str = "discrete", **task_kwargs: Any):
    """A batch of ``num_envs`` suite environments of the usv domain (seeded per episode)."""
    kwargs = dict(task_kwargs)
    if action_mode != "discrete":
        kwargs["action_mode"] = action_mode
    return suite.load_batch("usv", task, num_envs, task_kwargs=kwargs)


def reseed_env(env, seed: int) -> None:
    """Reseed the task's random state (the scene of the next episode) from ``seed``."""
    reseed_env_random(env.task.random, seed)


@runtime_checkable
class EpisodeSeeded(Protocol):
    """A stochastic policy that restarts its random stream for every scene."""

    def seed_episode(self, seed: int) -> None: ...


def run_episode(
    env,
    policy,
    seed: int,
    on_step: Callable[[Any, Any], None] | None = None,
    decide: Callable[[Any], tuple[Any, int]] | None = None,
) -> tuple[Any, int, list[int]]:
    """Play one episode from the scene ``seed`` draws; returns (task flags, steps, choices).

    ``on_step(env, timestep)`` is called after the reset and after every step (recording).
    ``decide(observation) -> (action, choice)`` replaces ``policy.act`` for policies that
    report which sub-agent acted (the ensemble's ``choose``); the choices are returned.
    """
    reseed_env(env, seed)
    policy.reset()
    if isinstance(policy, EpisodeSeeded):
        policy.seed_episode(seed)
    timestep = env.reset()
    if on_step is not None:
        on_step(env, timestep)
    steps, choices = 0, []
    while not timestep.last():
        if decide is None:
            action = policy.act(timestep.observation)
        else:
            action, choice = decide(timestep.observation)
            choices.append(choice)
        timestep = env.step(action)
        steps += 1
        if on_step is not None:
            on_step(env, timestep)
    return env.task.flags, steps, choices


@dataclasses.dataclass(frozen=True)
class PlayedEpisode:
    """How one episode of `run_episodes` went."""

    flags: Any
    """The task's `EpisodeFlags` at its end."""
    steps: int
    """Control steps it took."""
    choices: tuple[int, ...] = ()
    """With ``choices``: the sub-agent the ensemble chose at each step."""
    collision_step: int | None = None
    """With ``choices``: the step at which its first collision began (None without one)."""


def run_episodes(batch, policy, seeds: Sequence[int], choices: bool = False,
                 owners: Sequence[int] | None = None) -> list[PlayedEpisode]:
    """Play one episode per scene seed on ``batch``'s environments, up to ``batch.num_envs`` at
    once; returns each seed's `PlayedEpisode`, in order. With ``choices`` the policy acts
    through ``choose_batch`` (the ensemble's) and the results record its choices.

    The batch restarts every environment first. Each slot then plays a seed's episode to its
    end, and the next pending seed's; spare slots stay as they are. Episode k is the episode
    `run_episode` plays from ``seeds[k]``: in a batch of a given size the same bits whichever
    slot plays it and whatever the other slots play; across batch sizes the same to
    floating-point rounding (MuJoCo's contact solver rounds differently in models of other
    sizes, by about 1e-15 m/s at a contact).
    A policy with ``act_batch`` acts for every slot in one call per step: a stateless one, or a
    `SlotPolicy`, told of each episode's start (``start_slots``) and given each row's slot
    (``slots=``). Any other policy acts through one copy per slot, reset (and seeded, if
    `EpisodeSeeded`) at each episode's start, as `run_episode` does. With ``owners`` (one per
    seed), several networks play: ``act_batch(observations, owners of their episodes)``
    (`agents.group.StackedGreedy`, `agents.ensemble.StackedEnsemble`).
    """
    play = _Playing(batch, policy, seeds, choices, owners)
    live = play.begin()
    while len(live):
        acting = ~play.restarting[live]
        actions = np.zeros(len(live), dtype=np.float64 if batch.action_mode == "course"
                           else np.int64)
        if acting.any():
            actions[acting] = play.act(live[acting])
        live = play.step(live, actions)
    return play.results


class _Playing:
    """`run_episodes`'s state: each slot's episode, steps, choices and first collision, and
    the pending seeds."""

    def __init__(self, batch, policy, seeds: Sequence[int], choices: bool,
                 owners: Sequence[int] | None) -> None:
        self.batch, self.policy, self.seeds, self.choices = batch, policy, seeds, choices
        self.owners = None if owners is None else np.asarray(owners)
        self.slots = min(batch.num_envs, len(seeds))
        self.per_slot = None if hasattr(policy, "act_batch") else [
            copy.deepcopy(policy) for _ in range(self.slots)]
        self.slot_policy = policy if isinstance(policy, SlotPolicy) else None
        n = batch.num_envs
        self.episode_of = np.full(n, -1)
        self.restarting = np.zeros(n, dtype=bool)  # their next step starts an episode
        self.steps = np.zeros(n, dtype=np.int64)
        self.results: list[PlayedEpisode | None] = [None] * len(seeds)
        self.chosen: list[list[int]] = [[] for _ in range(n)]
        self.collided_at: list[int | None] = [None] * n
        self.pending = iter(range(len(seeds)))
        self.store: dict[str, np.ndarray] = {}

    def begin(self) -> np.ndarray:
        """Start the first episodes and restart the whole batch; the live slots."""
        for slot in range(self.slots):
            self.start(slot)
        for slot in range(self.slots, self.batch.num_envs):  # spare: reset deterministically
            reseed_env_random(self.batch.random[slot], 0)
        if self.per_slot is None:
            self.policy.reset()
        self.store = {k: v.copy() for k, v in self.batch.reset().observation.items()}
        self.restarting[:] = False
        return np.flatnonzero(self.episode_of >= 0)

    def start(self, slot: int) -> None:
        """Give ``slot`` the next pending seed's episode (or nothing, when none is left)."""
        episode = next(self.pending, None)
        self.episode_of[slot] = -1 if episode is None else episode
        if episode is None:
            return
        reseed_env_random(self.batch.random[slot], self.seeds[episode])
        self.chosen[slot], self.collided_at[slot] = [], None
        if self.per_slot is not None:
            self.per_slot[slot].reset()
            if isinstance(self.per_slot[slot], EpisodeSeeded):
                self.per_slot[slot].seed_episode(self.seeds[episode])
        if self.slot_policy is not None:
            self.slot_policy.start_slots(np.array([slot]))
        self.restarting[slot] = True

    def act(self, rows: np.ndarray):
        """The actions of slots ``rows`` on their current observations."""
        observations = {key: value[rows] for key, value in self.store.items()}
        return _act(self.policy, self.per_slot, observations, rows,
                    self.chosen if self.choices else None,
                    None if self.owners is None else self.owners[self.episode_of[rows]],
                    self.slot_policy is not None)

    def step(self, live: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Step slots ``live``, record the episodes that ended and start the next ones; the
        slots live now."""
        timestep = self.batch.step(actions, env_ids=live)
        for key, value in timestep.observation.items():
            self.store[key][live] = value
        self.steps[live] = np.where(timestep.step_type == int(dm_env.StepType.FIRST), 0,
                                    self.steps[live] + 1)
        self.restarting[live] = False
        if self.choices:
            for slot in live[self.batch.core.flags["collided"][live]]:
                if self.collided_at[slot] is None:
                    self.collided_at[slot] = int(self.steps[slot]) - 1
        for slot in live[timestep.step_type == int(dm_env.StepType.LAST)]:
            self.results[self.episode_of[slot]] = PlayedEpisode(
                self.batch.flags(slot), int(self.steps[slot]), tuple(self.chosen[slot]),
                self.collided_at[slot])
            self.start(slot)
        return np.flatnonzero(self.episode_of >= 0)


def _act(policy, per_slot, observations: dict[str, np.ndarray], rows: np.ndarray,
         chosen: list[list[int]] | None, owners: np.ndarray | None, by_slot: bool):
    """The actions for the observations of slots ``rows``: one batched call, or one call per
    slot's own copy of the policy; with ``chosen`` (one list per slot) through the ensemble's
    ``choose_batch``, appending each slot's choice to its list; with ``owners`` (the network of
    each row) through ``act_batch(observations, owners)``; ``by_slot``: a `SlotPolicy`, told
    each row's slot."""
    where = {"slots": rows} if by_slot else {}
    if owners is not None:
        return policy.act_batch(observations, owners, **where)
    if chosen is not None:
        actions, picks = policy.choose_batch(observations, **where)
        for slot, pick in zip(rows, picks.tolist(), strict=True):
            chosen[slot].append(pick)
        return actions
    if per_slot is None:
        return policy.act_batch(observations, **where)
    return [per_slot[slot].act({k: v[i] for k, v in observations.items()})
            for i, slot in enumerate(rows)]


def reseed_env_random(random: np.random.RandomState, seed: int) -> None:
    """Reseed one environment's random state from ``seed`` (its next episode's scene)."""
    random.seed(seed % 2**32)
