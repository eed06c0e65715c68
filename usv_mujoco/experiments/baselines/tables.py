"""The baselines' tables, written from their records (``assets/baselines``): one per training
task, each learner's evaluation success over seeds (mean and 95% t interval,
`usv_mujoco.experiments.statistics.seed_summary`), mean successful path, environment steps and
training wall time, the paper's methods beside them where the caller gives their rows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from usv_mujoco.experiments.baselines.job import read_records
from usv_mujoco.experiments.baselines.plan import ALGORITHMS, LABELS, TASKS, VARIANTS
from usv_mujoco.experiments.statistics import SeedSummary, seed_summary
from usv_mujoco.io import atomic_write_text

TABLES_FILE = "tables.md"


@dataclasses.dataclass(frozen=True)
class Reference:
    """A paper method's row beside the learners (on the main scene)."""

    label: str
    success: SeedSummary
    """Its evaluation success over its training seeds."""
    path_m: float | None
    """Its mean successful path over those seeds (m)."""
    steps: str = ""
    """Its training budget, as text."""


def _cell(summary: SeedSummary) -> str:
    """``mean [low, high]`` of a rate's summary in % (``-`` where no seed has a value), the t
    interval clipped to the rates' range [0, 100] (few seeds that disagree widely reach past
    it)."""
    if summary.mean is None:
        return "-"
    text = f"{100 * summary.mean:.1f}"
    if summary.ci95 is not None:
        lo, hi = (min(max(100 * bound, 0.0), 100.0) for bound in summary.ci95)
        text += f" [{lo:.1f}, {hi:.1f}]"
    return text


def _metric(records: Sequence[Mapping[str, Any]], variant: str, name: str) -> SeedSummary:
    return seed_summary({str(r["seed"]): r["evaluation"]["metrics"][variant][name]
                         for r in records})


def rows(records: Sequence[Mapping[str, Any]], task: str) -> list[list[str]]:
    """The table rows of ``task``'s learners: learner, evaluated on, seeds, success % of the
    final and of the best-validated policy, path m, environment steps, training wall time (s),
    each over the seeds."""
    out = []
    for algorithm in ALGORITHMS:
        cells = [r for r in records if r["task"] == task and r["algorithm"] == algorithm]
        if not cells:
            continue
        steps = sorted({r["env_steps"] for r in cells})
        train = seed_summary({str(r["seed"]): r["wall_s"]["train"] for r in cells})
        for variant in VARIANTS[task]:
            path = _metric(cells, variant, "path_length_successful_m")
            best = _cell(seed_summary({str(r["seed"]): r["best_validated"]["metrics"][variant]
                                       ["success_rate"] for r in cells}))
            out.append([LABELS[algorithm], f"`{variant}`", str(len(cells)),
                        _cell(_metric(cells, variant, "success_rate")), best,
                        "-" if path.mean is None else f"{path.mean:.2f}",
                        "/".join(f"{s:,}" for s in steps), f"{train.mean:.0f}"])
    return out


def table(records: Sequence[Mapping[str, Any]], task: str,
          reference: Sequence[Reference] = ()) -> str:
    """``task``'s table (markdown), ``reference`` rows (the paper's methods) after the
    learners', on the main scene."""
    lines = ["| learner | evaluated on | seeds | success % [95%] | best-validated success % "
             "| path m, successful | env steps | train s |", "|---|---|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows(records, task)]
    for ref in reference:
        path = "-" if ref.path_m is None else f"{ref.path_m:.2f}"
        lines.append(f"| {ref.label} | `{VARIANTS[task][0]}` | {len(ref.success.by_seed)} | "
                     f"{_cell(ref.success)} | | {path} | {ref.steps} | |")
    return "\n".join(lines)


def tables(records: Sequence[Mapping[str, Any]],
           reference: Mapping[str, Sequence[Reference]] | None = None) -> str:
    """Every training task's table under its heading (markdown)."""
    reference = reference or {}
    parts = [f"### `{task}`\n\n{table(records, task, reference.get(task, ()))}\n"
             for task in TASKS]
    return "\n".join(parts)


def headline(records: Sequence[Mapping[str, Any]]) -> str:
    """The README's table: each learner's mean success % over seeds on every evaluated task
    (its seeds in brackets where fewer than the most any learner has)."""
    tasks = [(task, variant) for task in TASKS for variant in VARIANTS[task]]
    lines = ["| learner | " + " | ".join(f"`{v}`" for _, v in tasks) + " |",
             "|---|" + "---|" * len(tasks)]
    most = max((sum(r["task"] == t and r["algorithm"] == a for r in records)
                for t in TASKS for a in ALGORITHMS), default=0)
    for algorithm in ALGORITHMS:
        cells = []
        for task, variant in tasks:
            mine = [r for r in records if r["task"] == task and r["algorithm"] == algorithm]
            summary = _metric(mine, variant, "success_rate") if mine else None
            text = "-" if summary is None else f"{100 * summary.mean:.1f}"
            cells.append(text if not mine or len(mine) == most else f"{text} ({len(mine)})")
        lines.append(f"| {LABELS[algorithm]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write(folder: str | Path, out: str | Path,
          reference: Mapping[str, Sequence[Reference]] | None = None) -> Path:
    """`tables` of the records in ``folder``, written to ``out/tables.md``."""
    path = Path(out) / TABLES_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, tables(read_records(folder), reference))
