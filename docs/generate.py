"""Write the manual's generated tables into its pages: ``python docs/generate.py``.

A table named ``NAME`` lies between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` in the
README or a page under ``docs/``. Tables of facts the code holds (`BLOCKS`) are written here
from the functions that own them, the results among them from the records shipped beside the
policies (`usv_mujoco.experiments.paper.results_tables`); tables of measurements (`MEASURED`)
are written by their benchmarks (``python benchmarks/<name>.py --readme``,
`benchmarks.readme_table`), and every copy must agree. ``--check`` writes nothing and exits 1
naming every stale table; ``tests/test_docs.py`` runs the same check.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_BLOCK = re.compile(r"<!-- ([\w-]+):start -->\n(.*?)<!-- \1:end -->", re.S)


def id_table() -> str:
    """The Gymnasium ids of the suite's tasks (`usv_mujoco.envs.registration`)."""
    from usv_mujoco.envs.registration import env_id
    from usv_mujoco.suite.task_table import TASKS

    lines = ["| id | float32 twin | suite task | what it is |", "|---|---|---|---|"]
    lines += [f"| `{env_id(name)}` | `{env_id(name, 'scaled')}` | `{name}` | {entry.summary} |"
              for name, entry in TASKS.items()]
    return "\n".join(lines)


def _training_steps(method: str) -> int:
    """Environment steps the shipped policy of ``method`` trained for (its metrics.csv)."""
    import csv

    from usv_mujoco.experiments.methods.loaders import default_policies_dir

    with open(default_policies_dir() / method / "metrics.csv", newline="") as rows:
        return sum(int(row["steps"]) for row in csv.DictReader(rows))


def baselines_reference(made) -> dict:
    """The paper's trained methods beside the baselines on the main scene: the default
    profile's record over its training seeds, and the environment steps its shipped seed
    trained for (`usv_mujoco.experiments.baselines.tables`)."""
    from usv_mujoco.experiments.baselines.tables import Reference
    from usv_mujoco.experiments.paper import results_tables as results

    record = made.records["default"]
    subs = sum(map(_training_steps, ("obstacle_avoidance", "goal_approaching")))
    steps = {"ensemble": f"{_training_steps('ensemble'):,} + sub-agents' {subs:,}",
             "per_ddqn": f"{_training_steps('per_ddqn'):,}",
             "dueling_dqn": f"{_training_steps('dueling_dqn'):,}",
             "linear_voting": f"sub-agents' {subs:,}", "rank_voting": f"sub-agents' {subs:,}"}
    rows = []
    for method, trained in steps.items():
        paths = [record.per_seed[str(s)][method].path_length_successful_m
                 for s in record.training_seeds]
        known = [p for p in paths if p is not None]
        rows.append(Reference(f"{results.LABELS[method]} (paper's method)",
                              record.across_seeds[method],
                              sum(known) / len(known) if known else None, trained))
    return {"path_planning": rows}


def _blocks() -> dict[str, Callable[[], str]]:
    import functools

    from usv_mujoco.experiments.baselines import job as baselines
    from usv_mujoco.experiments.baselines import tables as baseline_tables
    from usv_mujoco.experiments.methods import readings
    from usv_mujoco.experiments.paper import results_tables as results
    from usv_mujoco.suite import tables

    shipped = functools.cache(results.shipped)
    records = functools.cache(lambda: baselines.read_records(ROOT / "assets" / "baselines"))
    return {
        "baselines-tables": lambda: baseline_tables.tables(records(),
                                                           baselines_reference(shipped())),
        "baselines-headline": lambda: baseline_tables.headline(records()),
        "results-table": lambda: results.seeds_table(shipped()),
        "shipped-table": lambda: results.shipped_table(shipped()),
        "readings-effect-table": lambda: results.readings_effect_table(shipped()),
        "levers-table": lambda: results.levers_table(shipped()),
        "results-findings": lambda: results.findings(shipped()),
        "replicate-table": lambda: results.replicate_table(shipped()),
        "profiles": readings.profile_table,
        "readings": readings.readings_table,
        "ids": id_table,
        "tasks": tables.task_table,
        "actions": tables.action_table,
        "observations": tables.observation_table,
        "observations-paper": lambda: tables.observation_table("paper"),
        "layout": tables.layout_table,
        "layout-paper": lambda: tables.layout_table("paper"),
        "rewards": tables.reward_table,
        "rewards-paper": lambda: tables.reward_table("paper"),
    }


MEASURED = ("speed-table", "startup-table", "sb3-table")
"""Tables of measurements: the benchmarks' (each benchmark's ``--readme`` writes its table
wherever it lies). A table that lies in several pages must read the same in each. The results
tables are `BLOCKS`, written from the shipped records (`results_tables`)."""


def pages(root: Path = ROOT) -> list[Path]:
    """The files that may hold tables: the README and every page of the manual."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def found(text: str) -> dict[str, str]:
    """Each table of ``text``: its name and its lines (without the markers)."""
    return {name: body for name, body in _BLOCK.findall(text)}


def replace(text: str, name: str, table: str) -> str:
    """``text`` with table ``name``'s lines replaced by ``table``."""
    return re.sub(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)",
                  lambda match: match[1] + table.rstrip("\n") + "\n" + match[2], text, flags=re.S)


def stale(root: Path = ROOT) -> list[str]:
    """What differs from what the code writes: ``page: table`` for each stale or unknown
    table, and each measured table whose copies disagree."""
    blocks, problems, measured = _blocks(), [], {}
    for page in pages(root):
        for name, body in found(page.read_text()).items():
            where = f"{page.relative_to(root)}: {name}"
            if name in MEASURED:
                measured.setdefault(name, set()).add(body)
            elif name not in blocks:
                problems.append(f"{where} (unknown; known: {[*blocks, *MEASURED]})")
            elif body != blocks[name]().rstrip("\n") + "\n":
                problems.append(where)
    problems += [f"{name}: its copies differ" for name, bodies in measured.items()
                 if len(bodies) > 1]
    return problems


def write(root: Path = ROOT) -> list[Path]:
    """Write every code-generated table into the pages that hold it; the pages changed."""
    from usv_mujoco.io import atomic_write_text

    blocks, changed = _blocks(), []
    for page in pages(root):
        text = page.read_text()
        updated = text
        for name in found(text):
            if name in blocks:
                updated = replace(updated, name, blocks[name]())
        if updated != text:
            atomic_write_text(page, updated)
            changed.append(page)
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 naming each stale table")
    args = parser.parse_args(argv)
    if args.check:
        problems = stale()
        for problem in problems:
            print(f"stale: {problem}", file=sys.stderr)
        return 1 if problems else 0
    for page in write():
        print(f"wrote {page.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
