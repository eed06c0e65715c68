"""Learning curves: trailing means and the plot `agents.training.train` writes (no torch)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from agents.files import atomic_write_bytes


def rolling_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start)."""
    values = np.asarray(values, dtype=np.float64)
    sums = np.concatenate([[0.0], np.cumsum(values)])
    ends = np.arange(1, len(values) + 1)
    counts = np.minimum(ends, window)
    return (sums[ends] - sums[ends - counts]) / counts


def write_learning_curve(path: Path, rows: list[dict[str, Any]], window: int) -> None:
    """Return per episode (and its rolling mean) above rolling success, if recorded."""
    from matplotlib.figure import Figure  # no pyplot: no global backend state, Agg canvas

    episodes = [r["episode"] for r in rows]
    returns = [r["return"] for r in rows]
    has_success = bool(rows) and "success" in rows[-1]
    fig = Figure(figsize=(7, 5 if has_success else 3), layout="constrained")
    axes = fig.subplots(2 if has_success else 1, 1, sharex=True, squeeze=False)[:, 0]
    axes[0].plot(episodes, returns, lw=0.6, alpha=0.4, label="return")
    axes[0].plot(episodes, rolling_mean(returns, window), label=f"rolling mean ({window})")
    axes[0].set_ylabel("episode return")
    axes[0].legend(loc="lower right")
    if has_success:
        success = [float(r.get("success", np.nan)) for r in rows]
        axes[1].plot(episodes, rolling_mean(success, window))
        axes[1].set_ylim(-0.05, 1.05)
        axes[1].set_ylabel(f"rolling success ({window})")
    axes[-1].set_xlabel("episode")
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=100)
    atomic_write_bytes(path, png.getvalue())
