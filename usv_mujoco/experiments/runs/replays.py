"""Playing a method's episode and recording it, for trajectory figures and HTML replays.

A replay is an episode of `rollout.run_episodes`, played in a single environment (whose arena
has the visuals a recording reads) as the batch of one it is, and filmed by a hook.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from agents.episodes import Hooks
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.runs.rollout import make_env, run_episodes
from usv_mujoco.io import check_target
from usv_mujoco.render import EpisodeRecorder, Recording, write_html


class _Filmed(Hooks):
    """Films a single environment after its reset and after every step."""

    def __init__(self, env: Any) -> None:
        self.env, self.recorder = env, EpisodeRecorder(env)

    def started(self, slots: np.ndarray, episodes, timestep) -> None:
        self.recorder(self.env)

    def stepped(self, slots: np.ndarray, actions: np.ndarray, timestep) -> None:
        self.recorder(self.env)


def record_episode(env: Any, policy: Any, seed: int, method: str = "",
                   task: str | None = None) -> Recording:
    """Play one episode of ``policy`` (of registry method ``method``) from scene ``seed`` in
    ``env``, a single environment (`rollout.make_env`), and record it; the environment is
    reset first, so the recording's clock starts at 0, and is left at the episode's end.

    The recording carries the sub-agent chosen at each step when the method chooses between
    sub-agents (the ensemble).
    """
    names = registry.METHODS[method].choice_names if method in registry.METHODS else ()
    env.reset()
    film = _Filmed(env)
    played, = run_episodes(env.batch, policy, [seed], choices=bool(names), hooks=(film,))
    return film.recorder.recording(env, seed=seed, flags=played.flags.as_dict(), method=method,
                                   task=task, choices=list(played.choices) if names else None,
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
    env = make_env(task, seed, registry.method(method).action_mode, terminate_on_collision=False,
                   profile=chosen.scenes)
    return record_episode(env, policy, seed, method=method, task=task)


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
