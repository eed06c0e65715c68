"""One sweep point as a job: its maneuvering figures and straight run, or (retraining first)
its evaluation.

Every point is a deterministic function of its `PointJob`, so results do not depend on the
backend that runs it or on how many run at once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import shutil
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import default_policies_dir, method_dir
from usv_mujoco.experiments.runs.evaluation import PolicySource, evaluate
from usv_mujoco.experiments.runs.training import SeedRun, TrainingSetup, train_into
from usv_mujoco.experiments.statistics import mean_interval
from usv_mujoco.experiments.sweeps.axes import Point
from usv_mujoco.experiments.sweeps.records import (
    Maneuvering,
    MethodAtPoint,
    Outcome,
    Robustness,
)
from usv_mujoco.experiments.sweeps.spec import SweepSpec
from usv_mujoco.vessel.maneuvering import maneuvering_figures, straight_run


@dataclasses.dataclass(frozen=True)
class PointJob:
    """Everything a worker needs to compute one point (picklable, paths absolute)."""

    spec: SweepSpec
    """The sweep."""
    point: Point
    """The point."""
    point_dir: str
    """Where the point's retrained policies go."""


def run_point(job: PointJob) -> Outcome:
    """Compute one point: its status, result or error, and wall time.

    Never raises for a failing point: the error is returned, so the other points go on.
    """
    start = time.perf_counter()
    try:
        if job.spec.study == "maneuvering":
            result = _maneuvering(job.spec, job.point)
        else:
            result = _robustness(job)
    except Exception as exc:  # a failing point is reported with its error; the others go on
        return Outcome("failed", time.perf_counter() - start,
                       error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
    return Outcome("ok", time.perf_counter() - start, result)


def _maneuvering(spec: SweepSpec, point: Point) -> Maneuvering:
    """The point's vessel's calm-water trials, and its straight run in the point's wind."""
    vessel = point.vessel(spec.base)
    return Maneuvering(maneuvering_figures(vessel),
                       straight_run(vessel, point.weather().get("wind"), seed=spec.seed))


def _task_kwargs(spec: SweepSpec, point: Point) -> Mapping[str, Any]:
    """The suite's task arguments at ``point``: its vessel, and its current, wind and waves
    where swept."""
    current = point.current()
    return {"vessel": point.vessel(spec.base),
            **({} if current is None else {"current": current}), **point.weather()}


def _robustness(job: PointJob) -> Robustness:
    spec, point = job.spec, job.point
    kwargs = _task_kwargs(spec, point)
    methods: dict[str, MethodAtPoint] = {}
    policies, retrain_wall = spec.policies_dir, None
    if spec.retrain:
        start = time.perf_counter()
        policies = str(_retrain(spec, kwargs, Path(job.point_dir)))
        retrain_wall = time.perf_counter() - start
    for method in spec.methods:  # one evaluation per method, to time each
        start = time.perf_counter()
        report, episodes = evaluate([method], episodes=spec.episodes, seed=spec.seed,
                                    task=spec.task, workers=1, task_kwargs=kwargs,
                                    source=PolicySource(
                                        policies,
                                        policy_vessel=None if spec.retrain else spec.base))
        runs = episodes[method]
        reached = [r for r in runs if r.goal_reached]
        methods[method] = MethodAtPoint(
            report.methods[method],
            path_length_m_ci=mean_interval([r.path_length_m for r in reached]),
            time_to_goal_s_ci=mean_interval([r.time_to_goal_s for r in reached]),
            min_clearance_m_ci=mean_interval(
                [r.min_clearance_m for r in runs if math.isfinite(r.min_clearance_m)]),
            wall_time_s=time.perf_counter() - start)
    return Robustness(methods, retrain_wall, policies if spec.retrain else None)


def _retrain(spec: SweepSpec, task_kwargs: Mapping[str, Any], point_dir: Path) -> Path:
    """Train the needed methods at the point from scratch; returns its policies directory."""
    shutil.rmtree(point_dir, ignore_errors=True)  # no best policy left over from a failed try
    policies = point_dir / "policies"
    policies.mkdir(parents=True)
    for method in registry.trained_policies(spec.methods):
        train_into(method, [SeedRun(spec.seed, point_dir / "training" / method, policies)],
                   TrainingSetup(episodes=spec.retrain_episodes, task_kwargs=task_kwargs,
                                 progress=False,
                                 command=f"usv-mujoco sweep --retrain (point {point_dir.name})"))
    return policies


def policy_digests(spec: SweepSpec) -> dict[str, str]:
    """SHA-256 of every policy the sweep evaluates without retraining, by method.

    Part of every point's spec, so that points evaluated with other policies are not reused.
    """
    if spec.study != "robustness" or spec.retrain:
        return {}
    root = Path(spec.policies_dir) if spec.policies_dir else default_policies_dir()
    digests = {}
    for method in registry.trained_policies(spec.methods):
        digest = hashlib.sha256()
        for path in sorted(p for p in method_dir(root, method).iterdir() if p.is_file()):
            digest.update(path.name.encode() + b"\0" + path.read_bytes())
        digests[method] = digest.hexdigest()
    return digests
