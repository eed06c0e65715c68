"""Running independent jobs: on this machine's cores (``local``) or on a Ray cluster (``ray``).

Evaluation chunks, sweep points and training runs are pure functions of their arguments, so
running them in worker processes (``spawn``: no state inherited from the parent) or as Ray tasks
gives the same results as running them here, in any order. Each worker limits torch to one
thread, so workers do not oversubscribe the cores.

Local workers never outlive the run (POSIX). Each holds the read end of a pipe (its
lifeline) whose only write end stays in the parent; a thread in the worker blocks on it and
ends the worker when it closes. The kernel closes it when the parent dies in any way (SIGKILL
too), and the parent closes it when the jobs stop early (an error, Ctrl-C, SIGTERM).

Workers are spawned with SIGINT and SIGTERM blocked, a mask they hold from their first
instruction. SIGINT stays blocked: Ctrl-C reaches the terminal's whole process group, and the
parent alone decides what an interrupt stops. SIGTERM is unblocked once a worker has started
(its imports done): killed earlier, a worker would leave the library probe its imports run
(glfw's, via mujoco) writing into a closed pipe, and a traceback on the terminal.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator
from multiprocessing.connection import Connection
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


def _init_pool_worker(lifeline: Connection) -> None:
    """Set up a started local worker: ended when its lifeline closes, SIGTERM delivered."""
    threading.Thread(target=_exit_with_parent, args=(lifeline,), name="lifeline",
                     daemon=True).start()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    _init_worker()


def _exit_with_parent(lifeline: Connection) -> None:
    """Block until the parent's end of the lifeline closes, then end this process at once."""
    try:
        lifeline.recv_bytes()  # the parent never writes: this returns only by EOF or error
    except (EOFError, OSError):
        pass
    os._exit(1)


def run_jobs(
    function: Callable[..., T], jobs: Iterable[tuple[Any, ...]], workers: int
) -> Iterator[tuple[tuple[Any, ...], T | BaseException]]:
    """Yield ``(job, function(*job))`` as jobs finish, or ``(job, exception)`` if one raised.

    With one worker (or one job) the jobs run here, in order; otherwise in a pool of ``workers``
    spawned processes. A job whose worker died yields the pool's exception. If the caller stops
    early (an exception, an interrupt, or closing this generator), the workers are ended at
    once instead of finishing the queued jobs.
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
    lifeline, parent_end = context.Pipe(duplex=False)
    pool = concurrent.futures.ProcessPoolExecutor(
        min(workers, len(jobs)), mp_context=context, initializer=_init_pool_worker,
        initargs=(lifeline,),
    )
    finished = False
    try:
        with _blocked(signal.SIGINT, signal.SIGTERM):  # workers are spawned here: inherited
            futures = {pool.submit(function, *job): job for job in jobs}
        for future in concurrent.futures.as_completed(futures):
            try:
                yield futures[future], future.result()
            except Exception as exc:  # noqa: BLE001 - includes a dead worker's BrokenProcessPool
                yield futures[future], exc
        finished = True
    finally:
        if not finished:
            parent_end.close()  # every worker exits now, whatever it was doing
        pool.shutdown(wait=True, cancel_futures=True)
        parent_end.close()
        lifeline.close()


@contextlib.contextmanager
def _blocked(*signals: signal.Signals) -> Iterator[None]:
    """Hold ``signals`` back from this thread while the block runs; they are delivered (to
    their handlers: KeyboardInterrupt, the CLI's SIGTERM handler) when it ends."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, set(signals))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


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
