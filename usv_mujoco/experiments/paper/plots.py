"""Matplotlib figures of the reproduction report: trajectories (the paper's Figures 12 and 13)
and learning curves. Figures are drawn on an Agg canvas (no pyplot state) and written
atomically as PNG.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from agents.curves import rolling_mean
from usv_mujoco.experiments.runs.records import Metrics
from usv_mujoco.io import atomic_write_bytes
from usv_mujoco.suite import constants

CHOICE_COLOURS = {"CA": "tab:blue", "TA": "tab:purple"}
"""Trail colours of the ensemble's sub-agent choices."""


def _save(fig: Figure, path: str | Path) -> Path:
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=110)
    atomic_write_bytes(path, png.getvalue())
    return Path(path)


def draw_episode(ax, recording, title: str) -> None:
    """One episode on an axis: goal, obstacle tracks, the vessel's path, collisions marked."""
    half = constants.ARENA_HALF_SIZE_M
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_facecolor("#e8f1f8")
    if recording.goal_centre is not None:
        w, h = recording.goal_size
        gx, gy = recording.goal_centre
        ax.add_patch(Rectangle((gx - w / 2, gy - h / 2), w, h, color="tab:green", alpha=0.5,
                               label="goal"))
    tracks = recording.obstacles_xy
    for k in range(tracks.shape[1]):
        ax.plot(tracks[:, k, 0], tracks[:, k, 1], color="tab:red", lw=1, alpha=0.5)
        ax.add_patch(Circle(tracks[0, k], recording.obstacle_radius, color="tab:red",
                            alpha=0.25))
        ax.add_patch(Circle(tracks[-1, k], recording.obstacle_radius, color="tab:red",
                            alpha=0.8))
    xy = recording.usv_xy
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    if recording.choices is not None and len(recording.choices) == len(segments):
        names = [recording.choice_names[c] for c in recording.choices]
        colours = [CHOICE_COLOURS.get(n, "black") for n in names]
        ax.add_collection(LineCollection(segments, colors=colours, lw=2))
        for name, colour in CHOICE_COLOURS.items():
            if name in names:
                ax.plot([], [], color=colour, lw=2, label=name)
    else:
        ax.add_collection(LineCollection(segments, colors="black", lw=2))
    ax.add_patch(Circle(xy[-1], recording.hull_radius, fill=False, color="black"))
    ax.plot(*xy[0], marker="o", color="black", ms=4)
    flags = recording.flags
    if flags.get("path_planning_success", flags.get("success")):
        outcome = "success"
    elif flags.get("left_arena"):
        outcome = "left the arena"
    else:
        outcome = "collision" if flags.get("collided") else "goal not reached"
    ax.set_title(f"{title}\n{outcome}, {flags.get('path_length_m', float('nan')):.1f} m",
                 fontsize=9)
    ax.tick_params(labelsize=7)
    if recording.choices is not None:
        ax.legend(loc="lower right", fontsize=7)


def trajectory_figure(
    recordings: Mapping[str, Sequence], path: str | Path, title: str = ""
) -> Path:
    """Grid of episodes: one row per method, one column per scene (same scenes per column)."""
    methods = list(recordings)
    cols = max(len(v) for v in recordings.values())
    fig = Figure(figsize=(3.0 * cols, 3.2 * len(methods)), layout="constrained")
    axes = fig.subplots(len(methods), cols, squeeze=False)
    for row, method in enumerate(methods):
        for col in range(cols):
            ax = axes[row, col]
            if col < len(recordings[method]):
                draw_episode(ax, recordings[method][col], f"{method}, scene {col + 1}")
            else:
                ax.axis("off")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def learning_curves_figure(
    curves: Mapping[str, Sequence[Mapping]], path: str | Path, window: int = 100
) -> Path:
    """Rolling training success vs episode for each trained method (from metrics.csv rows)."""
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    for method, rows in curves.items():
        episodes = [int(r["episode"]) for r in rows]
        success = [float(r["success"]) for r in rows]
        ax.plot(episodes, rolling_mean(np.array(success), window), label=method)
        validation = [(int(r["episode"]), float(r["validation_success"])) for r in rows
                      if r.get("validation_success") not in (None, "")]
        if validation:
            ax.plot(*zip(*validation, strict=True), ls="none", marker=".",
                    color=ax.lines[-1].get_color())
    ax.set_xlabel("training episode")
    ax.set_ylabel(f"success (rolling {window}; dots: greedy validation)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    return _save(fig, path)


def success_path_figure(per_seed: Mapping[str, Mapping[str, Metrics]],
                        methods: Sequence[str], path: str | Path, title: str) -> Path:
    """Success against mean path length (successful episodes) of each method, one point per
    training seed (``per_seed``: seed -> method -> metrics), the methods' means as crosses."""
    fig = Figure(figsize=(7, 5), layout="constrained")
    ax = fig.add_subplot()
    for k, method in enumerate(methods):
        colour = f"C{k}"
        points = [(m[method].path_length_successful_m, 100 * m[method].success_rate)
                  for m in per_seed.values() if m[method].path_length_successful_m is not None]
        if not points:
            continue
        x, y = np.asarray(points).T
        ax.scatter(x, y, color=colour, alpha=0.6, label=f"{method} ({len(points)} seeds)")
        ax.scatter([x.mean()], [y.mean()], color=colour, marker="X", s=120, edgecolor="black")
    ax.set_xlabel("mean path length of successful episodes (m)")
    ax.set_ylabel("success on the evaluation scenes (%)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.collections:
        ax.legend(fontsize=8)
    return _save(fig, path)
