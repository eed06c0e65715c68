"""The sweep's plot: every figure against every axis, with 95% bands."""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import numpy as np

from usv_mujoco.experiments.statistics import Z95, wilson_interval
from usv_mujoco.experiments.sweeps.axes import CURRENT, WIND_AXES, Axis
from usv_mujoco.experiments.sweeps.spec import SweepSpec
from usv_mujoco.experiments.sweeps.tables import STRAIGHT_RUN_METRICS, Row

_REL_TOL = 1e-9


def axis_slice(
    rows: Sequence[Row], axes: Sequence[Axis], axis: Axis
) -> tuple[list[Row], list[str]]:
    """Rows to plot against ``axis``, and the other paths averaged over.

    Another axis is held at its base value where some point has it there (always so one at a
    time); otherwise the rows are averaged (pooled) over its values.
    """
    kept, averaged = list(rows), []
    for other in axes:
        if other.path == axis.path:
            continue
        at_base = [r for r in kept if math.isclose(r[other.path], other.base, rel_tol=_REL_TOL)]
        if any(math.isclose(r[other.path], other.base, rel_tol=_REL_TOL) for r in rows):
            kept = at_base
        else:
            averaged.append(other.path)
    return kept, averaged


def _pooled_rate(rows: Sequence[Row], name: str) -> tuple[float, float, float]:
    """Pooled rate and Wilson interval of rows (same episodes, summed counts)."""
    n = sum(int(r["episodes"]) for r in rows)
    k = sum(round(r[name] * r["episodes"]) for r in rows)
    low, high = wilson_interval(k, n)
    return k / n, low, high


def _pooled_path_length(rows: Sequence[Row]) -> tuple[float, float, float] | None:
    """Mean path length over goal-reaching episodes of rows, with a normal 95% interval."""
    groups = [(round(r["goal_rate"] * r["episodes"]), r["path_length_m"],
               r["path_length_m_std"] or 0.0) for r in rows if r["path_length_m"] is not None]
    total = sum(n for n, _, _ in groups)
    if total == 0:
        return None
    mean = sum(n * m for n, m, _ in groups) / total
    if total < 2:
        return mean, math.nan, math.nan
    squares = sum((n - 1) * s * s + n * (m - mean) ** 2 for n, m, s in groups)
    half = Z95 * math.sqrt(squares / (total - 1) / total)
    return mean, mean - half, mean + half


WEATHER_LABELS = {
    "wind_speed": "mean wind speed (m/s, NORSOK gusts)",
    "wind_direction": "wind direction (deg, where it blows, from east)",
    "wave_height": "significant wave height Hs (m, JONSWAP)",
    "wave_period": "peak period Tp (s, JONSWAP)",
    "wave_direction": "wave direction (deg, where they travel, from east)",
}
"""Axis labels of the weather axes (`usv_mujoco.experiments.sweeps.axes.WEATHER_AXES`)."""


def _axis_label(axis: Axis) -> str:
    if axis.path == CURRENT:
        return "current speed (m/s, flowing east, across the route)"
    if axis.path in WEATHER_LABELS:
        return WEATHER_LABELS[axis.path]
    return f"{axis.path} (base {axis.base:.4g})"


def _curve(kept: Sequence[Row], path: str, metric: str,
           method: str) -> tuple[list[float], list[tuple[float, float, float]]]:
    """The points of one line: each value of axis ``path`` with (value, low, high) of
    ``metric`` (a method's pooled rate or path with its 95% band; without a method, the mean
    of the finite values and no band); values where nothing is finite are left out."""
    xs, values = [], []
    for x in sorted({r[path] for r in kept}):
        group = [r for r in kept if r[path] == x and (not method or r["method"] == method)]
        if method and metric == "success_rate":
            value = _pooled_rate(group, metric)
        elif method:
            value = _pooled_path_length(group)
        else:
            finite = [r[metric] for r in group if r[metric] is not None]
            value = (float(np.mean(finite)), math.nan, math.nan) if finite else None
        if value is not None:
            xs.append(x)
            values.append(value)
    return xs, values


def maneuvering_panels(spec: SweepSpec) -> list[tuple[str, str]]:
    """(column, label) of the maneuvering plot's panels: the calm-water trials where a vessel
    path is swept (they do not change with the wind), the straight run's drift angle and speed
    loss where a wind axis is (in calm air it neither drifts nor loses speed)."""
    paths = {a.path for a in spec.resolved_axes}
    panels = []
    if paths - set(WIND_AXES):
        panels += [("top_speed_m_s", "top speed (m/s)"),
                   ("turning_diameter_m", "turning diameter (m)"),
                   ("stopping_distance_m", "stopping distance (m)"),
                   ("zigzag_overshoot_deg", "10/10 zig-zag overshoot (deg)")]
    if paths & set(WIND_AXES):
        panels += [("drift_angle_deg", "straight run: drift angle (deg, + to port)"),
                   ("speed_loss", "straight run: speed loss (-)")]
    return panels


def plot_png(spec: SweepSpec, rows: Sequence[Row]) -> bytes:
    """PNG of every figure vs every axis: success rate and path length per method (Wilson /
    normal 95% bands) for robustness, `maneuvering_panels` for maneuvering."""
    from matplotlib.figure import Figure

    panels = (maneuvering_panels(spec) if spec.study == "maneuvering" else
              [("success_rate", "success rate"), ("path_length_m", "path length (m)")])
    axes = spec.resolved_axes
    fig = Figure(figsize=(4.2 * len(panels), 3.2 * len(axes)), layout="constrained")
    grid = fig.subplots(len(axes), len(panels), squeeze=False)
    for i, axis in enumerate(axes):
        kept, averaged = axis_slice(rows, axes, axis)
        fixed = [a.path for a in axes if a.path != axis.path and a.path not in averaged]
        note = "; ".join(filter(None, [
            f"{', '.join(fixed)} at base" if fixed else "",
            f"averaged over {', '.join(averaged)}" if averaged else "",
        ]))
        for j, (metric, label) in enumerate(panels):
            ax = grid[i][j]
            for method in (spec.methods if spec.study == "robustness" else ("",)):
                xs, values = _curve(kept, axis.path, metric, method)
                ax.plot(xs, [v[0] for v in values], marker="o", label=method or None)
                if method:
                    ax.fill_between(xs, [v[1] for v in values], [v[2] for v in values],
                                    alpha=0.2)
            ax.axvline(axis.base, color="grey", linestyle=":", linewidth=1)
            ax.set_xlabel(_axis_label(axis))
            ax.set_ylabel(label)
            if note:
                ax.set_title(note, fontsize=8)
            if metric == "success_rate":
                ax.set_ylim(-0.02, 1.02)
                ax.legend(fontsize=8)
    title = f"{spec.study} sweep of the {spec.preset} vessel"
    if spec.study == "robustness":
        title += f" ({spec.episodes} episodes per point, seed {spec.seed}"
        title += ", retrained per point)" if spec.retrain else ", policies of the base vessel)"
    elif any(metric in STRAIGHT_RUN_METRICS for metric, _ in panels):
        title += f" (straight run north at top speed, gusts of seed {spec.seed})"
    fig.suptitle(title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


# -- command line ----------------------------------------------------------------------------------
