"""Playing episodes: the scene seeds, the environments methods act in, and `run_episodes`.

Every episode a method plays (evaluation, validation, a replay, a sweep point) is played by
`run_episodes` over a batch of `suite.load_batch` (a replay's: a single environment as the
batch of one it is, `USVEnvironment.batch`), through the one episode engine,
`agents.episodes.play`; training plays through the same engine (`agents.training.train_group`).
What a caller keeps of the episodes is a hook on the engine (`agents.episodes.Hooks`).

Three seed streams keep the scenes apart: training episode k of a run seeded S meets the scene
`agents.seeds.episode_seed` (S, k) draws, validation episode k `validation_seed` (S, k), and
evaluation episode k `evaluation_seed` (S, k). Each draws from its own keys
(`numpy.random.SeedSequence` inputs): ``[S, tag, k]`` with the stream's tag
(`VALIDATION_STREAM`, `EVALUATION_STREAM`), and for training ``[S, k]`` below
`agents.seeds.PLAIN_KEY_EPISODES` (smaller than either tag, so after numpy's zero padding
the second words differ) or a key with a spawn key past it (longer than any of these).
No two streams share a key, for any seed and any number of episodes, so validation and
evaluation scenes are held out from training and from each other. (A scene seed is 32 bits:
distinct keys draw the same seed by chance, about once in 2^32 pairs.)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.episodes import Episode, Hooks, play
from agents.policy import episode_policy
from agents.seeds import SeedKey
from usv_mujoco import suite
from usv_mujoco.suite.batch import available_cores
from usv_mujoco.suite.batch import check_seed as check_seed  # the one seed rule, re-exported

VALIDATION_STREAM = 0x5EED
"""The tag of the validation stream's keys ``[seed, tag, episode]``."""
EVALUATION_STREAM = 0xE7A1
"""The tag of the evaluation stream's keys ``[seed, tag, episode]``."""


def evaluation_key(seed: int, episode: int) -> SeedKey:
    """The key of evaluation episode ``episode`` of an evaluation seeded ``seed``."""
    return SeedKey((seed, EVALUATION_STREAM, episode))


def validation_key(seed: int, episode: int) -> SeedKey:
    """The key of validation episode ``episode`` of a training run seeded ``seed``."""
    return SeedKey((seed, VALIDATION_STREAM, episode))


def evaluation_seed(seed: int, episode: int) -> int:
    """Scene seed of evaluation episode ``episode`` of an evaluation seeded ``seed``."""
    return evaluation_key(seed, episode).seed()


def validation_seed(seed: int, episode: int) -> int:
    """Scene seed of validation episode ``episode`` of a training run seeded ``seed``."""
    return validation_key(seed, episode).seed()


def make_env(task: str, seed: int = 0, action_mode: str = "discrete", **task_kwargs: Any):
    """A suite environment of the usv domain."""
    kwargs = {"random": seed, **task_kwargs}
    if action_mode != "discrete":
        kwargs["action_mode"] = action_mode
    return suite.load("usv", task, task_kwargs=kwargs)


def make_batch(task: str, num_envs: int, action_mode: str = "discrete", threads: int = 1,
               **task_kwargs: Any):
    """A batch of ``num_envs`` suite environments of the usv domain (seeded per episode),
    stepped on ``threads`` threads (`suite.load_batch`; the same bits for any count). One by
    default: where the experiments run several jobs at once, their worker processes already
    use the cores (`threads_per_worker`)."""
    kwargs = dict(task_kwargs)
    if action_mode != "discrete":
        kwargs["action_mode"] = action_mode
    return suite.load_batch("usv", task, num_envs, threads=threads, task_kwargs=kwargs)


def threads_per_worker(workers: int, num_envs: int) -> int:
    """The threads each of ``workers`` processes' batches of ``num_envs`` may use so that
    workers x threads stay within the cores this process may use (at least one)."""
    return max(1, min(num_envs, available_cores() // workers))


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
                 owners: Sequence[int] | None = None,
                 hooks: Sequence[Hooks] = ()) -> list[PlayedEpisode]:
    """Play one episode per scene seed on ``batch``'s environments, up to ``batch.num_envs`` at
    once, through the episode engine (`agents.episodes.play`); returns each seed's
    `PlayedEpisode`, in order. With ``choices`` the policy acts through ``choose_batch`` (the
    ensemble's) and the results record its choices; with ``owners`` (one per seed) several
    networks play, ``act_batch(observations, owners of their episodes)``
    (`agents.group.StackedGreedy`, `agents.ensemble.StackedEnsemble`); any other policy acts
    as `agents.policy.episode_policy` adapts it. ``hooks`` see the episodes too (a replay's
    recorder).

    Each slot plays a seed's episode to its end, and the next pending seed's; spare slots stay
    as they are. Episode k is a function of ``seeds[k]`` (and its owner) alone: in a batch of a
    given size the same bits whichever slot plays it and whatever the other slots play; across
    batch sizes the same to floating-point rounding (MuJoCo's contact solver rounds differently
    in models of other sizes, by about 1e-15 m/s at a contact).
    """
    plan = _Seeds(seeds, owners)
    actor = Choosing(policy, len(seeds)) if choices else episode_policy(
        policy, by_owner=owners is not None)
    outcomes = _Outcomes(batch, len(seeds), actor if choices else None)
    play(batch, actor, plan, (outcomes, *hooks),
         reseed=lambda slot, episode: reseed_env_random(batch.random[slot], episode.seed))
    return outcomes.results


class _Seeds:
    """The episodes of a list of scene seeds, each to the next free slot, in order."""

    def __init__(self, seeds: Sequence[int], owners: Sequence[int] | None) -> None:
        self.seeds = seeds
        self.owners = [0] * len(seeds) if owners is None else list(owners)
        self.pending = iter(range(len(seeds)))

    def next_episode(self, slot: int) -> Episode | None:
        k = next(self.pending, None)
        return None if k is None else Episode(self.seeds[k], self.owners[k], k)


class Choosing:
    """An ensemble's policy (``choose_batch``, a `SlotPolicy`) as an `EpisodePolicy` that
    keeps the sub-agent chosen at each step of each episode (``chosen[k]``: episode k's)."""

    def __init__(self, policy, episodes: int) -> None:
        self.policy = policy
        self.chosen: list[list[int]] = [[] for _ in range(episodes)]
        self.episode_of: dict[int, int] = {}

    def start_slots(self, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
        self.policy.start_slots(slots)
        for slot, episode in zip(slots.tolist(), episodes, strict=True):
            self.episode_of[slot] = episode.index

    def act_slots(self, observations, slots: np.ndarray) -> np.ndarray:
        actions, picks = self.policy.choose_batch(observations, slots=slots)
        for slot, pick in zip(slots.tolist(), picks.tolist(), strict=True):
            self.chosen[self.episode_of[slot]].append(pick)
        return actions


class _Outcomes(Hooks):
    """Each episode's `PlayedEpisode`: its flags and steps, and with a `Choosing` policy its
    choices and the step its first collision began."""

    def __init__(self, batch, episodes: int, choosing: Choosing | None) -> None:
        self.batch, self.choosing = batch, choosing
        self.results: list[PlayedEpisode | None] = [None] * episodes
        self.collided_at: dict[int, int | None] = {}
        self.steps = np.zeros(batch.num_envs, dtype=np.int64)

    def started(self, slots: np.ndarray, episodes: Sequence[Episode], timestep) -> None:
        self.steps[slots] = 0
        for slot in slots.tolist():
            self.collided_at[slot] = None

    def stepped(self, slots: np.ndarray, actions: np.ndarray, timestep) -> None:
        if self.choosing is None:
            return
        self.steps[slots] += 1
        for slot in slots[self.batch.core.flags["collided"][slots]].tolist():
            if self.collided_at[slot] is None:
                self.collided_at[slot] = int(self.steps[slot]) - 1

    def ended(self, slot: int, episode: Episode, steps: int) -> None:
        choices = () if self.choosing is None else tuple(self.choosing.chosen[episode.index])
        self.results[episode.index] = PlayedEpisode(self.batch.flags(slot), steps, choices,
                                                    self.collided_at[slot])


def reseed_env_random(random: np.random.RandomState, seed: int) -> None:
    """Reseed one environment's random state from ``seed`` (its next episode's scene)."""
    random.seed(seed % 2**32)
