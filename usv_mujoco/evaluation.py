"""Run methods on the same seeded episodes and summarise them like the paper's Tables 3 and 4.

Episode i of an evaluation seeded S reseeds the task with ``evaluation_seed(S, i)`` before its
reset, so every method meets the same scene (vessel start, goal, obstacle routes, current).
That stream is apart from the training episodes' (``agents.training.episode_seed``) and the
validation episodes' (``methods.validation_seed``): evaluation scenes are held out.
Evaluation runs with ``terminate_on_collision=False``: collisions are counted and the episode
goes on, so goal reaching and collision avoidance are measured separately, as in the paper.
Episodes are split over worker processes by (method, episode) and put back in order, so the
results do not depend on the number of workers.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import multiprocessing
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usv_mujoco import methods as methods_module
from usv_mujoco import suite

PAPER_RESULTS = {
    "rank_voting": {"success_rate": 0.52, "goal_rate": 0.55, "avoidance_rate": 0.91,
                    "path_length_m": 17.68},
    "linear_voting": {"success_rate": 0.57, "goal_rate": 0.63, "avoidance_rate": 0.94,
                      "path_length_m": 16.98},
    "ensemble": {"success_rate": 0.93, "goal_rate": 0.96, "avoidance_rate": 0.97,
                 "path_length_m": 17.96},
    "astar_orca": {"success_rate": 0.42, "goal_rate": 1.00, "avoidance_rate": 0.42,
                   "path_length_m": 16.43},
    "dueling_dqn": {"success_rate": 0.82, "goal_rate": 0.97, "avoidance_rate": 0.85,
                    "path_length_m": 18.32},
    "per_ddqn": {"success_rate": 0.80, "goal_rate": 0.98, "avoidance_rate": 0.81,
                 "path_length_m": 18.57},
}
"""The paper's Tables 3 and 4 (100 random episodes each)."""

RATE_METRICS = ("success_rate", "goal_rate", "avoidance_rate")


def evaluation_seed(seed: int, episode: int) -> int:
    """Scene seed of evaluation episode ``episode`` of an evaluation seeded ``seed``."""
    return int(np.random.SeedSequence([seed, 0xE7A1, episode]).generate_state(1)[0])


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode of one method."""

    episode: int
    success: bool
    """The task's own success: path planning (goal, no collision) in the main scenes,
    avoidance or goal reaching in the sub-target scenes."""
    goal_reached: bool
    collided: bool
    path_length_m: float
    time_to_goal_s: float
    min_clearance_m: float
    steps: int


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default)."""
    if n <= 0:
        raise ValueError(f"need at least one trial, got n={n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, {n}], got {successes}")
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def mcnemar_exact(first: Sequence[bool], second: Sequence[bool]) -> tuple[int, int, float]:
    """Exact two-sided McNemar test of paired outcomes on the same episodes.

    Returns (b, c, p): b episodes only ``first`` succeeded in, c only ``second``, and the
    probability of a split at least as uneven if both methods were equally good.
    """
    if len(first) != len(second):
        raise ValueError(f"paired outcomes differ in length: {len(first)} vs {len(second)}")
    b = sum(1 for x, y in zip(first, second, strict=True) if x and not y)
    c = sum(1 for x, y in zip(first, second, strict=True) if y and not x)
    n = b + c
    if n == 0:
        return b, c, 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2.0**n
    return b, c, min(1.0, 2.0 * tail)


def act_and_step(env, policy, timestep):
    """One step of ``policy``: a discrete action, or a continuous course for planners."""
    action = policy.act(timestep.observation)
    if getattr(policy, "continuous_course", False):
        env.task.override_next_course(action)
        return env.step(0)
    return env.step(action)


def run_episode(
    env, policy, seed: int, on_step: Callable[[Any, Any], None] | None = None
) -> tuple[Any, list[Any]]:
    """Play one episode from the scene ``seed`` draws; returns (task flags, timesteps).

    ``on_step(env, timestep)`` is called after the reset and after every step (recording).
    """
    env.task.random.seed(seed % 2**32)
    policy.reset()
    if hasattr(policy, "seed_episode"):  # stochastic policies restart their stream per episode
        policy.seed_episode(seed)
    timestep = env.reset()
    timesteps = [timestep]
    if on_step is not None:
        on_step(env, timestep)
    while not timestep.last():
        timestep = act_and_step(env, policy, timestep)
        timesteps.append(timestep)
        if on_step is not None:
            on_step(env, timestep)
    return env.task.flags, timesteps


def _evaluate_chunk(
    method: str,
    task: str,
    seed: int,
    episodes: Sequence[int],
    policies_dir: str | None,
    task_kwargs: dict[str, Any],
) -> list[EpisodeResult]:
    import torch

    torch.set_num_threads(1)
    kwargs = {**task_kwargs, "random": 0, "terminate_on_collision": False}
    env = suite.load("usv", task, task_kwargs=kwargs)
    policy = methods_module.load_method(method, policies_dir, seed=seed,
                                        vessel=task_kwargs.get("vessel"))
    results = []
    for i in episodes:
        flags, timesteps = run_episode(env, policy, evaluation_seed(seed, i))
        results.append(EpisodeResult(
            episode=i,
            success=flags.success,
            goal_reached=flags.goal_reached,
            collided=flags.collided,
            path_length_m=flags.path_length_m,
            time_to_goal_s=flags.time_to_goal_s,
            min_clearance_m=flags.min_clearance_m,
            steps=len(timesteps) - 1,
        ))
    return results


def summarise(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """The metrics of one method over its episodes, with Wilson 95% intervals for rates."""
    n = len(results)
    counts = {
        "success_rate": sum(r.success for r in results),
        "goal_rate": sum(r.goal_reached for r in results),
        "avoidance_rate": sum(not r.collided for r in results),
    }
    summary: dict[str, Any] = {"episodes": n}
    for name, count in counts.items():
        summary[name] = count / n
        summary[f"{name}_ci"] = list(wilson_interval(count, n))
    reached = [r for r in results if r.goal_reached]
    lengths = np.array([r.path_length_m for r in reached])
    times = np.array([r.time_to_goal_s for r in reached])
    clearances = np.array([r.min_clearance_m for r in results])
    summary["path_length_m"] = float(lengths.mean()) if len(lengths) else None
    summary["path_length_m_std"] = float(lengths.std(ddof=1)) if len(lengths) > 1 else None
    summary["time_to_goal_s"] = float(times.mean()) if len(times) else None
    finite = clearances[np.isfinite(clearances)]
    summary["min_clearance_m"] = float(finite.mean()) if len(finite) else None
    summary["min_clearance_m_min"] = float(finite.min()) if len(finite) else None
    return summary


def default_workers() -> int:
    """All cores of this machine."""
    return os.cpu_count() or 1


def evaluate(
    methods: Sequence[str],
    *,
    episodes: int,
    seed: int,
    task: str = "path_planning",
    workers: int | None = None,
    policies_dir: str | Path | None = None,
    progress: bool = False,
    task_kwargs: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], dict[str, list[EpisodeResult]]]:
    """Evaluate ``methods`` on the same ``episodes`` seeded episodes of ``task``.

    ``task_kwargs`` go to the suite (e.g. ``vessel``, ``current``), for robustness studies.
    Returns the report ``{"task", "seed", "episodes", "methods": {name: metrics}}`` and the
    per-episode results of each method.
    """
    for method in methods:
        if method not in methods_module.EVALUATION_METHODS:
            raise ValueError(
                f"unknown method {method!r}; valid methods: "
                f"{list(methods_module.EVALUATION_METHODS)}"
            )
    if len(set(methods)) != len(methods):
        raise ValueError(f"methods must be distinct, got {list(methods)}")
    valid_tasks = [t for _, t in suite.ALL_TASKS]
    if task not in valid_tasks:
        raise ValueError(f"unknown task {task!r}; valid tasks: {valid_tasks}")
    observed = set(suite.load("usv", task).observation_spec())
    for method in methods:
        needs = set(methods_module.required_keys(method))
        if not needs <= observed:
            fitting = [t for t in valid_tasks
                       if needs <= set(suite.load("usv", t).observation_spec())]
            raise ValueError(
                f"method {method!r} needs observations {sorted(needs - observed)} that task "
                f"{task!r} lacks; tasks it runs on: {fitting}"
            )
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    policies = None if policies_dir is None else str(policies_dir)
    task_kwargs = dict(task_kwargs or {})
    for method in methods:  # fail early, in this process, on missing or mismatched policies
        methods_module.load_method(method, policies, seed=seed)

    chunk = max(1, math.ceil(episodes / max(1, 2 * workers // max(1, len(methods)))))
    jobs = [
        (method, list(range(start, min(start + chunk, episodes))))
        for method in methods
        for start in range(0, episodes, chunk)
    ]
    per_method: dict[str, list[EpisodeResult]] = {m: [] for m in methods}
    from tqdm.auto import tqdm

    bar = tqdm(total=len(methods) * episodes, disable=not progress, unit="episode",
               desc=f"evaluate {task}")
    if workers == 1:
        for method, eps in jobs:
            per_method[method].extend(
                _evaluate_chunk(method, task, seed, eps, policies, task_kwargs)
            )
            bar.update(len(eps))
    else:
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
            futures = {
                pool.submit(_evaluate_chunk, method, task, seed, eps, policies, task_kwargs): method
                for method, eps in jobs
            }
            for future in concurrent.futures.as_completed(futures):
                results = future.result()
                per_method[futures[future]].extend(results)
                bar.update(len(results))
    bar.close()
    for method in methods:
        per_method[method].sort(key=lambda r: r.episode)
    report = {
        "task": task,
        "seed": seed,
        "episodes": episodes,
        "methods": {method: summarise(per_method[method]) for method in methods},
    }
    return report, per_method


def format_table(report: dict[str, Any]) -> str:
    """A plain-text table of the report with the paper's figures beside ours."""
    header = (
        f"{'method':14s} {'success':>16s} {'goal':>16s} {'no collision':>16s} "
        f"{'path m':>14s} {'clearance m':>11s}"
    )
    lines = [f"task {report['task']}, {report['episodes']} episodes, seed {report['seed']}",
             "ours (paper) — rates in %, path length over goal-reaching episodes", header]
    for method, m in report["methods"].items():
        paper = PAPER_RESULTS.get(method, {})

        def rate(name: str, paper=paper, m=m) -> str:
            ours = f"{100 * m[name]:5.1f}"
            theirs = f"({100 * paper[name]:3.0f})" if name in paper else "     "
            return f"{ours} {theirs}"

        length = "-" if m["path_length_m"] is None else f"{m['path_length_m']:5.2f}"
        if "path_length_m" in paper:
            length += f" ({paper['path_length_m']:5.2f})"
        clearance = "-" if m["min_clearance_m"] is None else f"{m['min_clearance_m']:.2f}"
        lines.append(
            f"{method:14s} {rate('success_rate'):>16s} {rate('goal_rate'):>16s} "
            f"{rate('avoidance_rate'):>16s} {length:>14s} {clearance:>11s}"
        )
    return "\n".join(lines)
