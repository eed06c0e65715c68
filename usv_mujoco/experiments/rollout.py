"""Playing episodes: the scene seeds, the environments methods act in, and the rollout loop.

Three seed streams keep the scenes apart: training episode k of a run seeded S meets the scene
`agents.training.episode_seed` (S, k) draws, validation episode k `validation_seed` (S, k), and
evaluation episode k `evaluation_seed` (S, k). Validation and evaluation scenes are therefore
held out from training, and from each other.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from usv_mujoco import suite

SEED_MAX = 2**32 - 1
"""Largest run seed: the suite seeds numpy's ``RandomState``, which takes 0 .. 2**32 - 1."""


def check_seed(seed: int, name: str = "seed") -> int:
    """``seed`` if it is an integer in 0 .. `SEED_MAX`; else ValueError naming ``name``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise ValueError(f"{name} must be an integer from 0 to {SEED_MAX} (2**32 - 1), "
                         f"got {seed!r}")
    return seed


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


def reseed_env(env, seed: int) -> None:
    """Reseed the task's random state (the scene of the next episode) from ``seed``."""
    env.task.random.seed(seed % 2**32)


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
