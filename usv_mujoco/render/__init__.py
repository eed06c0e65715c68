"""Replays: a recorded episode (`Recording`) written as a self-contained meshcat HTML file.

A leaf layer: it records what it is given (`EpisodeRecorder` reads a suite environment's
physics as the caller steps it) and writes HTML; it never runs a policy. A replay is one HTML
file that opens from disk in any browser, plays the episode once at real time and loads nothing
from the network. To play and record a method's episode, see `usv_mujoco.experiments.runs.replays`.
"""

from __future__ import annotations

import os
from pathlib import Path

from usv_mujoco.render.meshcat_html import write_html
from usv_mujoco.render.recording import EpisodeRecorder, Recording


def html_from_npz(npz_path: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> Path:
    """Write the HTML replay of a recording saved with `Recording.save_npz`."""
    return write_html(Recording.load_npz(npz_path), out_path)


__all__ = ["EpisodeRecorder", "Recording", "html_from_npz", "write_html"]
