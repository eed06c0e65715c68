"""The sweep's tables: tidy rows, the CSV, and the plain-text table the CLI prints."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Sequence

from usv_mujoco.experiments.runs.records import RATE_METRICS
from usv_mujoco.experiments.sweeps.records import MEAN_METRICS, Robustness, SweepPoint
from usv_mujoco.experiments.sweeps.spec import SweepSpec

Row = dict[str, float | int | str | None]
"""A tidy row: the swept values and one figure per column (a CSV row)."""
MANEUVERING_METRICS = (
    "top_speed_m_s", "turning_diameter_m", "stopping_distance_m", "zigzag_overshoot_deg"
)
"""The maneuvering study's calm-water trials (`ManeuveringFigures`), in CSV order."""
STRAIGHT_RUN_METRICS = ("drift_angle_deg", "speed_loss")
"""The maneuvering study's straight run in the point's wind (`StraightRun`), in CSV order
after the trials."""


def result_rows(spec: SweepSpec, records: Iterable[SweepPoint]) -> list[Row]:
    """Tidy rows of the successful points: one per point (maneuvering) or point x method.

    Swept paths hold absolute values; every rate and mean has ``_ci_low`` and ``_ci_high``.
    """
    rows = []
    for record in records:
        if not record.outcome.ok:
            continue
        values = dict(record.values)
        result = record.outcome.result
        if not isinstance(result, Robustness):
            rows.append({**values,
                         **{m: getattr(result.figures, m) for m in MANEUVERING_METRICS},
                         **{m: getattr(result.straight_run, m) for m in STRAIGHT_RUN_METRICS},
                         "wall_time_s": record.outcome.wall_time_s})
            continue
        for method in spec.methods:
            m = result.methods[method]
            row: Row = {**values, "method": method, "episodes": m.metrics.episodes}
            for name in RATE_METRICS + MEAN_METRICS:
                row[name] = m.value(name)
                row[f"{name}_ci_low"], row[f"{name}_ci_high"] = m.interval(name) or (None, None)
                if name == "path_length_m":
                    row["path_length_m_std"] = m.metrics.path_length_m_std
            row["min_clearance_m_min"] = m.metrics.min_clearance_m_min
            row["wall_time_s"] = m.wall_time_s
            if spec.retrain:
                row["retrain_wall_time_s"] = result.retrain_wall_time_s
            rows.append(row)
    return rows


def csv_text(spec: SweepSpec, records: Sequence[SweepPoint]) -> str:
    rows = result_rows(spec, records)
    paths = [a.path for a in spec.resolved_axes]
    if spec.study == "maneuvering":
        columns = [*paths, *MANEUVERING_METRICS, *STRAIGHT_RUN_METRICS, "wall_time_s"]
    else:
        columns = [*paths, "method", "episodes"]
        for name in RATE_METRICS + MEAN_METRICS:
            columns += [name, f"{name}_ci_low", f"{name}_ci_high"]
            if name == "path_length_m":
                columns.append("path_length_m_std")
        columns += ["min_clearance_m_min", "wall_time_s"]
        if spec.retrain:
            columns.append("retrain_wall_time_s")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row[c] is None else repr(row[c]) if isinstance(row[c], float)
                         else row[c] for c in columns])
    return buffer.getvalue()


def format_table(spec: SweepSpec, records: Sequence[SweepPoint]) -> str:
    """A plain-text table of a sweep's records, one line per point (and method)."""
    paths = [a.path for a in spec.resolved_axes]
    width = max(12, *(len(p) for p in paths))
    head = "".join(f"{p:>{width}s} " for p in paths)
    rows = result_rows(spec, records)
    if spec.study == "maneuvering":
        lines = [head + "top speed m/s  turning diam m  stop dist m  zig-zag overshoot deg  "
                        "drift angle deg  speed loss %"]
        for row in rows:
            cells = [_cell(row[m], 14) for m in MANEUVERING_METRICS]
            cells += [_cell(row["drift_angle_deg"], 22), _cell(100 * row["speed_loss"], 16)]
            lines.append("".join(f"{row[p]:>{width}.4g} " for p in paths) + " ".join(cells))
        return "\n".join(lines)
    lines = [head + f"{'method':14s} {'success % [95% CI]':>20s} {'goal %':>7s} "
             f"{'no coll. %':>10s} {'path m':>7s} {'wall s':>7s}"]
    for row in rows:
        success = (f"{100 * row['success_rate']:5.1f} [{100 * row['success_rate_ci_low']:4.1f},"
                   f"{100 * row['success_rate_ci_high']:5.1f}]")
        lines.append(
            "".join(f"{row[p]:>{width}.4g} " for p in paths)
            + f"{row['method']:14s} {success:>20s} {100 * row['goal_rate']:7.1f} "
            f"{100 * row['avoidance_rate']:10.1f} {_cell(row['path_length_m'], 7)} "
            f"{row['wall_time_s']:7.1f}"
        )
    return "\n".join(lines)


def _cell(value: float | None, width: int) -> str:
    return f"{'-':>{width}s}" if value is None else f"{value:{width}.3f}"


# -- plots -----------------------------------------------------------------------------------------
