"""Playing a method's episode and recording it, for trajectory figures and HTML replays.

A replay is an episode of `rollout.run_episodes` on a batch of one, recorded by a hook.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from agents.episodes import Episode, Hooks
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.runs.rollout import make_batch, run_episodes
from usv_mujoco.io import check_target
from usv_mujoco.render import EpisodeRecorder, Recording, write_html


class _Filmed(Hooks):
    """A batch of one as `EpisodeRecorder` reads an environment (its physics, its scene's
    obstacles and goal, its control timestep), filmed after the reset and every step."""

    def __init__(self, batch: Any) -> None:
        if batch.num_envs != 1:
            raise ValueError(f"a replay plays in a batch of one environment, got "
                             f"{batch.num_envs}")
        self.physics, self.task = batch.physics, batch.core.spec
        self._timestep = batch.n_sub_steps * float(batch.physics.model.ptr.opt.timestep)
        self.recorder = EpisodeRecorder(self)

    def control_timestep(self) -> float:
        return self._timestep

    def started(self, slots: np.ndarray, episodes, timestep) -> None:
        self.recorder(self)

    def stepped(self, slots: np.ndarray, actions: np.ndarray, timestep) -> None:
        self.recorder(self)

    def ended(self, slot: int, episode: Episode, steps: int) -> None:
        """Nothing more to film."""


def record_episode(batch: Any, policy: Any, seed: int, method: str = "",
                   task: str | None = None) -> Recording:
    """Play one episode of ``policy`` (of registry method ``method``) from scene ``seed`` on
    ``batch``, a new batch of one environment (`rollout.make_batch`; its clock is the
    recording's, from 0).

    The recording carries the sub-agent chosen at each step when the method chooses between
    sub-agents (the ensemble).
    """
    names = registry.METHODS[method].choice_names if method in registry.METHODS else ()
    film = _Filmed(batch)
    played, = run_episodes(batch, policy, [seed], choices=bool(names), hooks=(film,))
    return film.recorder.recording(
        film, seed=seed, flags=played.flags.as_dict(), method=method,
        task=task or film.task.name, choices=list(played.choices) if names else None,
        choice_names=names)


def play_and_record(method: str, task: str, seed: int,
                    policies_dir: str | os.PathLike[str] | None = None,
                    under: str | registry.Profile | None = None,
                    allow_other_profile: bool = False) -> Recording:
    """Play one episode of ``method`` in ``task`` under profile ``under`` (default: the
    default profile; its policies must have been trained under it unless
    ``allow_other_profile``) from scene ``seed``; collisions do not end it (as in
    evaluation)."""
    chosen = registry.profile(under)
    policy = registry.load_policy(method, policies_dir, seed=seed, under=chosen,
                                  allow_other_profile=allow_other_profile)
    batch = make_batch(task, 1, registry.method(method).action_mode, terminate_on_collision=False,
                       profile=chosen.scenes)
    return record_episode(batch, policy, seed, method=method, task=task)


def replay_to_html(
    method: str,
    task: str,
    seed: int,
    out_path: str | os.PathLike[str],
    policies_dir: str | os.PathLike[str] | None = None,
    under: str | registry.Profile | None = None,
    allow_other_profile: bool = False,
) -> Recording:
    """Play one episode of ``method`` in ``task`` (under profile ``under``) from scene ``seed``
    and write its HTML replay. Returns the recording.
    """
    check_target(out_path)  # fail before simulating
    recording = play_and_record(method, task, seed, policies_dir, under, allow_other_profile)
    write_html(recording, out_path)
    return recording
