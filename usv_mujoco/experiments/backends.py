"""Running independent jobs: on this machine's cores (``local``) or on a Ray cluster (``ray``).

Evaluation chunks, sweep points and training runs are pure functions of their arguments, so
running them in worker processes (``spawn``: no state inherited from the parent) or as Ray tasks
gives the same results as running them here, in any order. Each worker limits torch to one
thread, so workers do not oversubscribe the cores.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

BACKENDS = ("local", "ray")
"""Where jobs run: a process pool on this machine, or Ray tasks."""

T = TypeVar("T")


def default_workers() -> int:
    """All cores of this machine."""
    return os.cpu_count() or 1


def check_workers(workers: int | None) -> int:
    """``workers`` (default: all cores) if it is an integer >= 1; else ValueError naming it."""
    if workers is None:
        return default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    return workers


def _init_worker() -> None:
    try:
        import torch
    except ImportError:  # a worker that never loads a learned policy needs no torch
        return
    torch.set_num_threads(1)


def run_jobs(
    function: Callable[..., T], jobs: Iterable[tuple[Any, ...]], workers: int
) -> Iterator[tuple[tuple[Any, ...], T | BaseException]]:
    """Yield ``(job, function(*job))`` as jobs finish, or ``(job, exception)`` if one raised.

    With one worker (or one job) the jobs run here, in order; otherwise in a pool of ``workers``
    spawned processes. A job whose worker died yields the pool's exception.
    """
    jobs = list(jobs)
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            try:
                yield job, function(*job)
            except Exception as exc:  # noqa: BLE001 - the caller decides what a failure means
                yield job, exc
        return
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(
        min(workers, len(jobs)), mp_context=context, initializer=_init_worker
    ) as pool:
        futures = {pool.submit(function, *job): job for job in jobs}
        for future in concurrent.futures.as_completed(futures):
            try:
                yield futures[future], future.result()
            except Exception as exc:  # noqa: BLE001 - includes a dead worker's BrokenProcessPool
                yield futures[future], exc


def run_ray(
    function: Callable[..., T], jobs: Iterable[tuple[Any, ...]], workers: int,
    address: str | None = None,
) -> Iterator[tuple[tuple[Any, ...], T | BaseException]]:
    """Like `run_jobs`, one Ray task per job, on the cluster at ``address`` or a local Ray of
    ``workers`` CPUs. A Ray already initialised by the caller is used as it is and left running.
    """
    try:
        import ray
    except ImportError:
        raise ValueError(
            "the ray backend needs Ray: pip install 'usv-mujoco[ray]' (or pip install ray)"
        ) from None
    jobs = list(jobs)
    owned = not ray.is_initialized()
    if owned:
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(_ray_job)
        refs = {task.remote(function, job): job for job in jobs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    yield refs[ref], ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - the task raised or its worker died
                    yield refs[ref], exc
    finally:
        if owned:
            ray.shutdown()


def _ray_job(function: Callable[..., T], job: tuple[Any, ...]) -> T:
    _init_worker()
    return function(*job)


def run_on(
    backend: str, function: Callable[..., T], jobs: Iterable[tuple[Any, ...]], workers: int,
    ray_address: str | None = None,
) -> Iterator[tuple[tuple[Any, ...], T | BaseException]]:
    """`run_jobs` (``local``) or `run_ray` (``ray``)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {list(BACKENDS)}")
    if backend == "ray":
        return run_ray(function, jobs, workers, ray_address)
    return run_jobs(function, jobs, workers)
