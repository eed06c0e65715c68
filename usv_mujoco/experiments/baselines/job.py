"""The baselines job: the search, then every cell (learner x training task x seed), each a
resumable piece (`usv_mujoco.experiments.runs.pieces`) whose output is its record.

A record (one JSON file: ``search/<algorithm>__<candidate>.json`` or
``<task>__<algorithm>__<seed>.json``) names its learner, task and seed and holds the settings,
the library versions, the wall times, the learning curve (validation success against
environment steps) and, for a final cell, its metrics on each evaluation variant. Pieces run on
the local pool or Ray (`usv_mujoco.experiments.runs.backends.run_on`) and are recorded as each
finishes, so a stopped run loses at most the cells in flight. The search never sees an
evaluation scene.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from usv_mujoco.experiments.baselines import plan as plans
from usv_mujoco.experiments.runs.backends import run_on
from usv_mujoco.experiments.runs.pieces import Pieces
from usv_mujoco.io import locked_directory, read_json, write_json

PIECES_FILE = "pieces.json"
SEARCH_DIR = "search"
SEARCH_TAIL = 3
"""The search ranks candidates by their successful episodes in their last three validation
checks (300 episodes at the default 100 a check: steadier than the last check alone)."""


def cell_name(task: str, algorithm: str, seed: int) -> str:
    """A final cell's record name (its file stem)."""
    return f"{task}__{algorithm}__{seed}"


def search_name(algorithm: str, candidate: str) -> str:
    """A search candidate's record name (its file stem under ``search/``)."""
    return f"{algorithm}__{candidate.replace(' ', '_')}"


@dataclasses.dataclass(frozen=True)
class Job:
    """One piece: a cell to train and the variants to evaluate it on (none in the search)."""

    name: str
    cell: dict[str, Any]
    """`learners.Cell`'s fields."""
    variants: tuple[str, ...]
    evaluation_episodes: int
    evaluation_seed: int
    candidate: str | None = None
    """The search candidate it tries (None: a final cell)."""


def run_piece(job: Job) -> dict[str, Any]:
    """Train ``job``'s cell and evaluate it: its record (JSON data). Runs in a worker."""
    from usv_mujoco.experiments.baselines import learners, scoring

    cell = learners.Cell(**job.cell)
    trained = learners.train(cell)
    start = time.perf_counter()
    metrics = scoring.evaluate_variants(trained.act, job.variants, job.evaluation_seed,
                                        job.evaluation_episodes)
    best = scoring.evaluate_variants(trained.best_act, job.variants, job.evaluation_seed,
                                     job.evaluation_episodes)
    evaluation_s = time.perf_counter() - start
    return {
        "algorithm": cell.algorithm, "task": cell.task, "seed": cell.seed,
        "candidate": job.candidate, "hyperparameters": dict(cell.hyperparameters),
        "steps": cell.steps, "env_steps": trained.env_steps, "num_envs": cell.num_envs,
        "validation_episodes": cell.validation_episodes,
        "curve": [{"env_steps": s, "validation_success": v} for s, v in trained.curve],
        "wall_s": {"train": trained.train_s, "validation": trained.validation_s,
                   "evaluation": evaluation_s},
        "parameters_sha256": trained.parameters_sha256, "versions": learners.versions(),
        "evaluation": {"seed": job.evaluation_seed, "episodes": job.evaluation_episodes,
                       "metrics": {task: m.to_json() for task, m in metrics.items()}},
        "best_validated": {"env_steps": trained.best_steps,
                           "metrics": {task: m.to_json() for task, m in best.items()}},
    }


def _settings(job: Job) -> dict[str, Any]:
    return {"cell": job.cell, "variants": list(job.variants),
            "evaluation_episodes": job.evaluation_episodes,
            "evaluation_seed": job.evaluation_seed, "candidate": job.candidate}


def search_jobs(plan: plans.Plan) -> list[Job]:
    """The search: every learner's candidates on the search task, validated only."""
    return [Job(search_name(algorithm, name), _cell(plan, algorithm, plans.SEARCH_TASK,
                                                    plans.SEARCH_SEED, hyper, plan.search_steps),
                (), 0, plan.evaluation_seed, candidate=name)
            for algorithm in plans.ALGORITHMS
            for name, hyper in plans.candidates(algorithm).items()]


def _cell(plan: plans.Plan, algorithm: str, task: str, seed: int,
          hyper: Mapping[str, object], steps: int | None = None) -> dict[str, Any]:
    return {"algorithm": algorithm, "task": task, "seed": seed,
            "steps": plan.budgets[task] if steps is None else steps,
            "hyperparameters": dict(hyper), "num_envs": plan.num_envs,
            "checkpoints": plan.checkpoints, "validation_episodes": plan.validation_episodes}


def search_score(record: Mapping[str, Any]) -> int:
    """A search candidate's score: its successful episodes in its last `SEARCH_TAIL`
    validation checks (a count, so that equal shares tie exactly)."""
    episodes = record["validation_episodes"]
    return sum(round(point["validation_success"] * episodes)
               for point in record["curve"][-SEARCH_TAIL:])


def choose(records: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each learner's chosen candidate: the best `search_score`; a tie goes to the base
    settings (factor 1), then to the smaller learning rate. ``records``: the search's, by
    name."""
    chosen = {}
    for algorithm in plans.ALGORITHMS:
        names = plans.candidates(algorithm)
        scores = {name: search_score(records[search_name(algorithm, name)]) for name in names}
        order = sorted(names, key=lambda name: names[name] != dict(
            plans.BASE_HYPERPARAMETERS[algorithm]))  # stable: the base first, then by factor
        best = max(order, key=lambda name: scores[name])
        chosen[algorithm] = {"candidate": best, "hyperparameters": names[best],
                             "scores": scores}
    return chosen


def final_jobs(plan: plans.Plan, chosen: Mapping[str, Mapping[str, Any]]) -> list[Job]:
    """The final cells, seed by seed (a stopped run has whole seeds of every learner)."""
    return [Job(cell_name(task, algorithm, seed),
                _cell(plan, algorithm, task, seed, chosen[algorithm]["hyperparameters"]),
                plans.VARIANTS[task], plan.evaluation_episodes, plan.evaluation_seed)
            for seed in plan.seeds for task in plans.TASKS for algorithm in plans.ALGORITHMS]


def run_jobs(pieces: Pieces, folder: Path, jobs: Sequence[Job], backend: str, workers: int,
             ray_address: str | None = None) -> dict[str, dict[str, Any]]:
    """Each job's record, reusing finished pieces and running the rest, each recorded (and
    its record written to ``folder/<name>.json``) as soon as it ends."""
    records: dict[str, dict[str, Any]] = {}
    pending = []
    for job in jobs:
        path = folder / f"{job.name}.json"
        if pieces.finished(job.name, _settings(job), [path]):
            records[job.name] = read_json(path)
        else:
            pending.append(job)
    for (job,), record in run_on(backend, run_piece, [(job,) for job in pending], workers,
                                 ray_address):
        if isinstance(record, BaseException):
            raise record
        path = write_json(folder / f"{job.name}.json", record)
        wall = sum(record["wall_s"].values())
        pieces.record(job.name, _settings(job), None, wall, [path])
        records[job.name] = record
        print(f"baselines: {job.name} done in {wall:.0f} s", file=sys.stderr, flush=True)
    return records


def run(out: str | Path, plan: plans.Plan, backend: str = "local", workers: int = 1,
        ray_address: str | None = None) -> dict[str, Any]:
    """The whole job into ``out``: the search (unless ``plan.search`` is off), its choice
    (``out/chosen.json``), and every final cell; returns the choice and the final records."""
    with locked_directory(out, [SEARCH_DIR]) as folder:
        pieces = Pieces(folder / PIECES_FILE)
        if plan.search:
            search = run_jobs(pieces, folder / SEARCH_DIR, search_jobs(plan), backend, workers,
                              ray_address)
            chosen = choose(search)
        else:
            chosen = {a: {"candidate": "base", "hyperparameters":
                          dict(plans.BASE_HYPERPARAMETERS[a]), "scores": {}}
                      for a in plans.ALGORITHMS}
        write_json(folder / "chosen.json", {"plan": plan.to_json(), "chosen": chosen})
        records = run_jobs(pieces, folder, final_jobs(plan, chosen), backend, workers,
                           ray_address)
    return {"chosen": chosen, "records": records}


def read_records(folder: str | Path) -> list[dict[str, Any]]:
    """The final cells' records in ``folder`` (``<task>__<algorithm>__<seed>.json``)."""
    return [read_json(path) for path in sorted(Path(folder).glob("*__*__*.json"))]



def job_of(record: Mapping[str, Any]) -> Job:
    """The piece that made the final cell ``record`` (its settings as the record holds them)."""
    cell = {"algorithm": record["algorithm"], "task": record["task"], "seed": record["seed"],
            "steps": record["steps"], "hyperparameters": dict(record["hyperparameters"]),
            "num_envs": record["num_envs"], "checkpoints": len(record["curve"]),
            "validation_episodes": record["validation_episodes"]}
    evaluation = record["evaluation"]
    return Job(cell_name(record["task"], record["algorithm"], record["seed"]), cell,
               tuple(evaluation["metrics"]), evaluation["episodes"], evaluation["seed"])


COMPARED = ("env_steps", "parameters_sha256", "curve", "evaluation", "best_validated")
"""What a reproduced cell must equal in its record, to the bit (wall times and versions
aside)."""


def differences(record: Mapping[str, Any], again: Mapping[str, Any]) -> list[str]:
    """The `COMPARED` fields in which ``again`` differs from ``record`` (none: the same)."""
    return [key for key in COMPARED if record[key] != again[key]]
