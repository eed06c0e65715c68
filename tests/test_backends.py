"""Local workers never outlive their run: not a SIGKILLed parent, not a stopped generator."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import psutil
import pytest

from usv_mujoco.experiments.runs.backends import run_jobs

SLEEP_S = 120.0
"""How long each job would run: far longer than any wait below, so a worker that is gone at
the end of a wait was ended, not finished."""
WAIT_S = 15.0


def _workers(parent: psutil.Process, count: int) -> list[psutil.Process]:
    """The ``count`` pool workers of ``parent``, once all started."""
    for _ in range(int(WAIT_S / 0.1)):
        workers = [c for c in parent.children(recursive=True)
                   if "spawn_main" in " ".join(c.cmdline())]
        if len(workers) == count:
            return workers
        time.sleep(0.1)
    raise AssertionError(f"{count} workers did not start")


def _alive(processes: list[psutil.Process]) -> list[psutil.Process]:
    _, alive = psutil.wait_procs(processes, timeout=WAIT_S)
    return alive


def test_workers_die_with_a_sigkilled_parent():
    code = textwrap.dedent(f"""
        import time
        from usv_mujoco.experiments.runs.backends import run_jobs
        for _ in run_jobs(time.sleep, [({SLEEP_S},)] * 3, 2):
            pass
    """)
    parent = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.DEVNULL)
    workers = _workers(psutil.Process(parent.pid), 2)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    assert _alive(workers) == []


def test_stopping_early_ends_the_workers_instead_of_finishing_the_queue():
    jobs = run_jobs(time.sleep, [(0.0,), (SLEEP_S,), (SLEEP_S,), (SLEEP_S,)], 2)
    assert next(jobs) == ((0.0,), None)
    workers = _workers(psutil.Process(), 2)
    jobs.close()  # what an exception or an interrupt in the caller's loop amounts to
    assert _alive(workers) == []


def test_results_arrive_as_before():
    results = dict(run_jobs(divmod, [(7, 2), (9, 4), (1, 0)], 2))
    assert results[(7, 2)] == (3, 1) and results[(9, 4)] == (2, 1)
    assert isinstance(results[(1, 0)], ZeroDivisionError)


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_an_interrupted_evaluation_stops_at_once_with_its_workers(signum, status):
    command = [sys.executable, "-c", "import sys; from usv_mujoco.cli import main; "
               "sys.exit(main())", "evaluate", "--methods", "random", "--episodes", "100000",
               "--workers", "2", "--quiet"]
    # A session of its own: SIGINT goes to the whole group, as Ctrl-C in a terminal does.
    run = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, start_new_session=True)
    workers = _workers(psutil.Process(run.pid), 2)
    os.killpg(run.pid, signum)
    assert run.wait(timeout=WAIT_S) == status
    error = run.stderr.read()
    assert error == (f"usv-mujoco evaluate: interrupted by {signal.Signals(signum).name}; "
                     "evaluations are not resumed: rerun the command to evaluate again\n")
    assert _alive(workers) == []
