"""Run methods on the same seeded episodes and summarise them like the paper's Tables 3 and 4.

Episode i of an evaluation seeded S reseeds the task with ``evaluation_seed(S, i)`` before its
reset, so every method meets the same scene (vessel start, goal, obstacle routes, current).
That stream is apart from the training and validation episodes' (`rollout`): evaluation scenes
are held out. Evaluation runs with ``terminate_on_collision=False``: collisions are counted
and the episode goes on, so goal reaching and collision avoidance are measured separately, as
in the paper. Episodes are split over worker processes by (method, episode) and put back in
order, so the results do not depend on the number of workers.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usv_mujoco import suite
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.runs.backends import check_workers, run_jobs
from usv_mujoco.experiments.runs.records import EpisodeResult, Evaluation, Metrics
from usv_mujoco.experiments.runs.rollout import (
    check_seed,
    evaluation_seed,
    make_batch,
    reseed_env_random,
    run_episodes,
    threads_per_worker,
)
from usv_mujoco.experiments.statistics import wilson_interval
from usv_mujoco.suite import constants
from usv_mujoco.suite.usv import task_spec
from usv_mujoco.vessel.params import VesselParams

NUM_ENVS = 64
"""Environments of each job's batch (its model's size, whatever the job's episode count, so
that results are the same bits for any number of workers): one policy call per step scores
them all."""


def task_names() -> list[str]:
    """Every task of the usv domain."""
    return [t for _, t in suite.ALL_TASKS]


def check_task(task: str) -> str:
    """``task`` if the usv domain has it; else ValueError listing the valid ones."""
    if task not in task_names():
        raise ValueError(f"unknown task {task!r}; valid tasks: {task_names()}")
    return task


def check_fits(methods: Sequence[str], task: str, under: registry.Profile | None = None) -> None:
    """Raise unless ``task`` observes every key each of ``methods`` reads (under profile
    ``under``, default: the default profile)."""
    chosen = registry.profile(under)
    observed = set(task_spec(task, chosen.scenes).observation_keys)
    for name in methods:
        needs = set(registry.method(name, chosen).observation_keys)
        if not needs <= observed:
            fitting = [t for t in task_names()
                       if needs <= set(task_spec(t, chosen.scenes).observation_keys)]
            raise ValueError(
                f"method {name!r} needs observations {sorted(needs - observed)} that task "
                f"{task!r} lacks; tasks it runs on: {fitting}"
            )


@dataclasses.dataclass(frozen=True)
class PolicySource:
    """Where evaluated policies come from, and what they must agree with."""

    policies_dir: str | Path | None = None
    """The saved policies (None: the ones shipped for the profile ``under``)."""
    policy_vessel: VesselParams | None = None
    """The vessel their networks must have been trained on (None: the task's own; a
    robustness study passes its base vessel)."""
    under: str | registry.Profile | None = None
    """The profile they are evaluated under (None: the default profile)."""
    allow_other_profile: bool = False
    """Load policies trained under another profile (a deliberate cross-profile study)."""

    def load(self, method: str, seed: int, vessel: VesselParams | None) -> Any:
        """Method ``method``'s policy from this source, driving ``vessel``."""
        return registry.load_policy(method, None if self.policies_dir is None
                                    else str(self.policies_dir), seed=seed, vessel=vessel,
                                    policy_vessel=self.policy_vessel, under=self.under,
                                    allow_other_profile=self.allow_other_profile)


def _evaluate_chunk(method: str, task: str, seed: int, episodes: Sequence[int],
                    source: PolicySource, task_kwargs: Mapping[str, Any],
                    num_envs: int, threads: int) -> list[EpisodeResult]:
    import torch

    torch.set_num_threads(1)
    chosen = registry.profile(source.under)
    entry = registry.method(method, chosen)
    policy = source.load(method, seed, task_kwargs.get("vessel"))
    return play_evaluation(lambda batch: policy, task, seed, episodes,
                           {**task_kwargs, "profile": chosen.scenes},
                           EvaluationBatch(num_envs, entry.action_mode, threads))


@dataclasses.dataclass(frozen=True)
class EvaluationBatch:
    """The batch an evaluation's episodes play in."""

    num_envs: int = NUM_ENVS
    """Its environments (the same bits for any number of workers at a fixed size)."""
    action_mode: str = "discrete"
    """The actions the policy gives."""
    threads: int = 1
    """The batch's stepping threads (the same bits for any count)."""


def play_evaluation(make_policy: Callable[[Any], Any], task: str, seed: int,
                    episodes: Sequence[int], task_kwargs: Mapping[str, Any],
                    batch: EvaluationBatch = EvaluationBatch()) -> list[EpisodeResult]:
    """Evaluation episodes ``episodes`` of ``task`` seeded ``seed`` (the held-out scenes
    `evaluation_seed` draws, collisions counted without ending an episode), played by
    ``make_policy(batch)``'s policy; the one place every evaluated policy plays (the
    methods', the baselines')."""
    played_in = make_batch(task, batch.num_envs, batch.action_mode, batch.threads,
                           **{**task_kwargs, "terminate_on_collision": False})
    try:
        played = run_episodes(played_in, make_policy(played_in),
                              [evaluation_seed(seed, i) for i in episodes])
    finally:
        played_in.close()
    results = []
    for i, episode in zip(episodes, played, strict=True):
        flags = episode.flags
        results.append(EpisodeResult(
            episode=i,
            success=flags.success,
            goal_reached=flags.goal_reached,
            collided=flags.collided,
            path_length_m=flags.path_length_m,
            time_to_goal_s=flags.time_to_goal_s,
            min_clearance_m=flags.min_clearance_m,
            steps=episode.steps,
        ))
    return results


def summarise(results: Sequence[EpisodeResult]) -> Metrics:
    """The metrics of one method over its episodes, with Wilson 95% intervals for rates."""
    n = len(results)
    counts = {
        "success_rate": sum(r.success for r in results),
        "goal_rate": sum(r.goal_reached for r in results),
        "avoidance_rate": sum(not r.collided for r in results),
    }
    rates = {}
    for name, count in counts.items():
        rates[name] = count / n
        rates[f"{name}_ci"] = wilson_interval(count, n)
    reached = [r for r in results if r.goal_reached]
    times = np.array([r.time_to_goal_s for r in reached])
    clearances = np.array([r.min_clearance_m for r in results])
    # Two readings of the paper's Table 3 "path length": over the episodes that reach the goal
    # (a collision on the way included), and over the successful ones only.
    paths = {}
    for key, episodes in (("path_length_m", reached),
                          ("path_length_successful_m", [r for r in results if r.success])):
        lengths = np.array([r.path_length_m for r in episodes])
        paths[key] = float(lengths.mean()) if len(lengths) else None
        paths[f"{key}_std"] = float(lengths.std(ddof=1)) if len(lengths) > 1 else None
    finite = clearances[np.isfinite(clearances)]
    return Metrics(
        episodes=n, **rates, **paths,
        time_to_goal_s=float(times.mean()) if len(times) else None,
        min_clearance_m=float(finite.mean()) if len(finite) else None,
        min_clearance_m_min=float(finite.min()) if len(finite) else None,
    )


def evaluate(
    methods: Sequence[str],
    *,
    episodes: int,
    seed: int,
    task: str = "path_planning",
    workers: int | None = None,
    source: PolicySource = PolicySource(),
    progress: bool = False,
    task_kwargs: Mapping[str, Any] | None = None,
) -> tuple[Evaluation, dict[str, list[EpisodeResult]]]:
    """Evaluate ``methods`` on the same ``episodes`` seeded episodes of ``task``.

    ``task_kwargs`` go to the suite (e.g. ``vessel``, ``current``), for robustness studies;
    each job steps up to `NUM_ENVS` episodes together in a batch of `NUM_ENVS` environments
    (`rollout.run_episodes`). The saved policies (``source``) must have been trained on the
    task's vessel, or on ``source.policy_vessel`` where a robustness study says so, and under
    the profile ``source.under`` (default: the default profile) unless
    ``source.allow_other_profile``. Returns the `Evaluation` and the per-episode results of
    each method.
    """
    methods = registry.check_methods(methods)
    chosen = registry.profile(source.under)
    source = dataclasses.replace(source, under=chosen)
    check_fits(methods, check_task(task), chosen)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    check_seed(seed)
    workers = check_workers(workers)
    task_kwargs = dict(task_kwargs or {})
    for method in methods:  # fail early, in this process, on missing or mismatched policies
        source.load(method, seed, task_kwargs.get("vessel"))

    chunk = max(1, math.ceil(episodes / max(1, 2 * workers // max(1, len(methods)))))
    jobs = [
        (method, task, seed, list(range(start, min(start + chunk, episodes))), source,
         task_kwargs, NUM_ENVS, threads_per_worker(workers, NUM_ENVS))
        for method in methods
        for start in range(0, episodes, chunk)
    ]
    per_method: dict[str, list[EpisodeResult]] = {m: [] for m in methods}
    from tqdm.auto import tqdm

    with tqdm(total=len(methods) * episodes, disable=not progress, unit="episode",
              desc=f"evaluate {task}") as bar:
        for job, results in run_jobs(_evaluate_chunk, jobs, workers):
            if isinstance(results, BaseException):
                raise results
            per_method[job[0]].extend(results)
            bar.update(len(results))
    for method in methods:
        per_method[method].sort(key=lambda r: r.episode)
    report = Evaluation(task=task, seed=seed, episodes=episodes, profile=chosen.summary(),
                        methods={method: summarise(per_method[method]) for method in methods})
    return report, per_method


def format_table(report: Evaluation) -> str:
    """A plain-text table of the report with the paper's figures beside ours."""
    header = (
        f"{'method':14s} {'success':>16s} {'goal':>16s} {'no collision':>16s} "
        f"{'path m':>14s} {'clearance m':>11s}"
    )
    lines = [f"task {report.task}, {report.episodes} episodes, seed {report.seed}",
             "ours (paper) — rates in %, path length over goal-reaching episodes (collided ones "
             "included; the report also gives it over successful ones)", header]
    for name, m in report.methods.items():
        paper = registry.METHODS[name].paper if name in registry.METHODS else None

        def rate(metric: str, paper=paper, m=m) -> str:
            theirs = f"({100 * getattr(paper, metric):3.0f})" if paper else "     "
            return f"{100 * getattr(m, metric):5.1f} {theirs}"

        length = "-" if m.path_length_m is None else f"{m.path_length_m:5.2f}"
        if paper:
            length += f" ({paper.path_length_m:5.2f})"
        clearance = "-" if m.min_clearance_m is None else f"{m.min_clearance_m:.2f}"
        lines.append(
            f"{name:14s} {rate('success_rate'):>16s} {rate('goal_rate'):>16s} "
            f"{rate('avoidance_rate'):>16s} {length:>14s} {clearance:>11s}"
        )
    return "\n".join(lines)


def straight_line_m(episodes: int = 1000, seed: int = 0, task: str = "path_planning",
                    profile: str = "default") -> float:
    """The shortest path the evaluation scenes allow, averaged over them (m): from each
    scene's start straight to where the hull first touches the goal rectangle (the goal's
    distance from the start less the hull radius). No planner's mean path can be shorter."""
    check_seed(seed)
    batch = make_batch(task, NUM_ENVS, profile=registry.profile(profile).scenes)
    radius = batch.core.vessel.hull_radius
    total = 0.0
    for first in range(0, episodes, NUM_ENVS):
        ids = np.arange(min(NUM_ENVS, episodes - first))
        for k in ids:
            reseed_env_random(batch.random[k], evaluation_seed(seed, first + int(k)))
        batch.reset(ids)
        start, goal = batch.core.own_history[ids, -1], batch.core.goals[ids]
        gap = np.maximum(np.abs(start - goal) - 0.5 * np.asarray(constants.GOAL_SIZE_M), 0.0)
        total += float(np.maximum(np.hypot(gap[:, 0], gap[:, 1]) - radius, 0.0).sum())
    batch.close()
    return total / episodes
