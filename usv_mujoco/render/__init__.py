"""Replays: record an episode (`Recording`) and write it as a self-contained meshcat HTML file.

Rendering reads the physics and never writes it. A replay is one HTML file that opens from disk
in any browser, plays the episode once at real time and loads nothing from the network.

    from usv_mujoco.render import replay_to_html
    replay_to_html("ensemble", "path_planning", seed=3, out_path="replay.html")
"""

from __future__ import annotations

import os
from pathlib import Path

from usv_mujoco.render._files import check_target
from usv_mujoco.render.meshcat_html import write_html
from usv_mujoco.render.recording import Recording, record_episode


def replay_to_html(
    method: str,
    task: str,
    seed: int,
    out_path: str | os.PathLike[str],
    policies_dir: str | os.PathLike[str] | None = None,
) -> Recording:
    """Play one episode of ``method`` in ``task`` from scene ``seed`` and write its HTML replay.

    Collisions do not end the episode (as in evaluation). Returns the recording.
    """
    from usv_mujoco import suite
    from usv_mujoco.methods import load_method

    check_target(out_path)  # fail before simulating
    policy = load_method(method, policies_dir, seed=seed)
    env = suite.load("usv", task, task_kwargs={"random": seed, "terminate_on_collision": False})
    recording = record_episode(env, policy, seed, method=method, task=task)
    write_html(recording, out_path)
    return recording


def html_from_npz(npz_path: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> Path:
    """Write the HTML replay of a recording saved with `Recording.save_npz`."""
    return write_html(Recording.load_npz(npz_path), out_path)


__all__ = ["Recording", "html_from_npz", "record_episode", "replay_to_html", "write_html"]
