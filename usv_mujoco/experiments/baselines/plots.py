"""The baselines' learning curves: validation success against environment steps, the mean over
seeds and its spread (min to max), one figure per training task, every learner in it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usv_mujoco.experiments.baselines.job import read_records
from usv_mujoco.experiments.baselines.plan import ALGORITHMS, LABELS, TASKS


def curves(records: Sequence[Mapping[str, Any]], task: str,
           algorithm: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(environment steps (K,), success (seeds, K)) of ``algorithm`` on ``task`` (None
    without records): the seeds' checks are at the same steps."""
    cells = [r for r in records if r["task"] == task and r["algorithm"] == algorithm]
    if not cells:
        return None
    steps = np.array([p["env_steps"] for p in cells[0]["curve"]])
    success = np.array([[p["validation_success"] for p in r["curve"]] for r in cells])
    return steps, success


def figure(records: Sequence[Mapping[str, Any]], task: str, path: Path) -> Path:
    """``task``'s learning curves, saved to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for algorithm in ALGORITHMS:
        found = curves(records, task, algorithm)
        if found is None:
            continue
        steps, success = found
        line, = ax.plot(steps, 100 * success.mean(axis=0),
                        label=f"{LABELS[algorithm]} ({len(success)} seeds)")
        ax.fill_between(steps, 100 * success.min(axis=0), 100 * success.max(axis=0),
                        color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set(xlabel="environment steps", ylabel="validation success %", ylim=(-2, 102),
           title=f"{task}: mean over seeds, min to max shaded")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write(folder: str | Path, out: str | Path) -> list[Path]:
    """Every training task's figure of the records in ``folder``, as
    ``out/learning_curves_<task>.png``."""
    records = read_records(folder)
    return [figure(records, task, Path(out) / f"learning_curves_{task}.png") for task in TASKS]
