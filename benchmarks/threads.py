"""Why a batch's threads overlap or not: the lock, the cores the machine grants, the critical path.

Six parts in one run (measurements from the same run, and an extrapolation from them):

1. **Python's lock.** A pure-Python counting loop on the main thread, alone and while a second
   thread steps a sub-batch's compiled kernel back to back. Were the kernel (``mj_step``
   included) holding the lock, the loop would all but stop; released, the two share what the
   machine gives the process.
2. **Cores granted.** A compiled arithmetic loop without the lock (``nogil``) on 1 and on T
   threads: the process's CPU seconds per wall second. A free machine gives T; a shared one
   gives what its scheduler allots the process (Linux's autogroup shares the cores between
   sessions, not threads: one busy session beside ours caps a 2-core machine's process at one
   core, however many threads it runs). And the loop's iterations per CPU second on T threads
   over on one: below 1 where the host runs a core slower while the others are busy (a lone
   core's higher clock, shared caches), which bounds T threads' gain below T before any
   serial work.
3. **Critical path.** The batch stepped on T threads, each thread's work timed on its own CPU
   clock (which a loaded machine does not inflate the way it does wall time): the calling
   thread's serial work per step (the Python around the calls, every sub-batch's restarts and
   the other sub-batches' noise, the observations, its polls for the other threads to finish),
   its own sub-batch's (its noise and kernel), each other sub-batch's thread (its kernel, and
   its polls for the next step, `usv_mujoco.suite.handoff.POLLS`).
   The calling thread's own work is a step's least wall time: CPU per step on 1 thread /
   (serial + part 0) is the most T threads can give while the calling thread does that Python,
   however many cores there are (an upper bound, beside the speed-up measured).

4. **Hand-over.** One round trip, calling thread to a second thread and back, with nothing to
   do there: a ``ThreadPoolExecutor``'s ``submit(...).result()``, and the batch's compiled
   hand-over (`usv_mujoco.suite.handoff`: post, the other thread's wait, its post back) while
   the other thread is still polling, and after a pause of 1 ms, when it has gone to sleep and
   must be woken.
5. **Restarts.** How many environments of a one-thread batch start a new episode per step
   under random actions, and the calling thread's CPU per restart (`SceneCore.reset` of one
   environment at a time: its scene drawn in Python, laid out and begun in compiled calls).
6. **Many cores, extrapolated (not measured).** What T = 4, 16, 64 threads could give at each
   N, from part 3's rows: the calling thread keeps the one-thread row's serial work S and
   hands T - 1 sub-batches over one after another (H each: what handing one over cost it on
   ``--threads``), the kernels' K splits T ways: (S + K) / (S + K / T + (T - 1) H), every core
   as fast as one alone (part 2 says how far this host is from that).

Run: ``python benchmarks/threads.py [--envs 64 256] [--threads 2]``.
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from usv_mujoco import suite
from usv_mujoco.suite import core, handoff
from usv_mujoco.vessel.native import Specialized


@njit(nogil=True, cache=True)
def _arithmetic(n: int) -> float:
    total = 0.0
    for i in range(n):
        total += (i % 7) * 0.5
    return total


def _count_for(seconds: float) -> int:
    count, stop = 0, time.perf_counter() + seconds
    while time.perf_counter() < stop:
        count += 1
    return count


def lock_check(num_envs: int, seconds: float) -> float:
    """The counting loop's rate while a thread steps a kernel, over its rate alone."""
    batch = suite.load_batch("usv", "path_planning", num_envs, seeds=0, threads=1)
    batch.reset()
    batch.step(np.zeros(num_envs, np.int64))
    kernel = batch.core._kernels[(core.step_held, 0)]
    arguments = (batch.core._held_arguments(0, batch._parts[0]), batch.n_sub_steps,
                 batch.core.courses.copy(), np.ones(num_envs, bool))
    alone = _count_for(seconds)
    running = threading.Event()
    running.set()

    def spin() -> None:
        while running.is_set():
            kernel(*arguments)

    worker = threading.Thread(target=spin)
    worker.start()
    beside = _count_for(seconds)
    running.clear()
    worker.join()
    return beside / alone


def cores_granted(threads: int, seconds: float) -> tuple[float, float]:
    """``threads`` threads each running `_arithmetic`: CPU seconds per wall second, and the
    loop's iterations per CPU second (per thread)."""
    _arithmetic(10)
    stop, chunk = time.perf_counter() + seconds, 200_000
    calls = [0] * threads

    def work(k: int) -> None:
        while time.perf_counter() < stop:
            _arithmetic(chunk)
            calls[k] += 1

    workers = [threading.Thread(target=work, args=(k,)) for k in range(1, threads)]
    wall, cpu = time.perf_counter(), time.process_time()
    for worker in workers:
        worker.start()
    work(0)
    for worker in workers:
        worker.join()
    cpu = time.process_time() - cpu
    return cpu / (time.perf_counter() - wall), sum(calls) * chunk / cpu


class _Timed:
    """A call that adds its CPU time (the calling thread's clock) to ``spent``."""

    def __init__(self, function, spent: list[float]) -> None:
        self.function, self.spent = function, spent

    def __call__(self, *args):
        start = time.thread_time()
        try:
            return self.function(*args)
        finally:
            self.spent[0] += time.thread_time() - start


def _thread_clock(thread: threading.Thread) -> float:
    """``thread``'s CPU seconds so far."""
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


def critical_path(num_envs: int, threads: int, steps: int) -> dict[str, float]:
    """Microseconds of CPU per step on ``threads`` threads: the calling thread's work outside
    its own sub-batch's (``serial``: the Python around the calls, every sub-batch's restarts,
    the others' noise, the observations, the wait for the others), its sub-batch's (``part 0``:
    noise, kernel), each other sub-batch's thread, its kernel and its polls (``part k``), the
    process's CPU and the wall time, and the calling thread's CPU per sub-batch it hands over
    (``hand-over``: `usv_mujoco.suite.handoff.Crew.start`, its Python and its post)."""
    batch = suite.load_batch("usv", "path_planning", num_envs, seeds=0, threads=threads)
    rng = np.random.default_rng(0)
    batch.reset()
    for _ in range(50):  # compiled, the A* cache warm, the crew's threads started
        batch.step(rng.integers(5, size=num_envs))
    crew = [] if batch._crew is None else [batch._crew._workers[k].thread
                                           for k in range(1, threads)]
    spent, handing = [0.0], [0.0]
    scene = batch.core
    scene._step_part = _Timed(scene._step_part, spent)
    if batch._crew is not None:
        batch._crew.start = _Timed(batch._crew.start, handing)
    actions = rng.integers(5, size=(steps, num_envs))
    clocks = [_thread_clock(thread) for thread in crew]
    wall, cpu, own = time.perf_counter(), time.process_time(), time.thread_time()
    for action in actions:
        batch.step(action)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    own = time.thread_time() - own
    clocks = [_thread_clock(thread) - start for thread, start in zip(crew, clocks, strict=True)]
    per_step = 1e6 / steps
    figures = {"serial": (own - spent[0]) * per_step, "part 0": spent[0] * per_step,
               "cpu": cpu * per_step, "wall": wall * per_step,
               "hand-over": handing[0] * per_step / max(threads - 1, 1)}
    for k, seconds in enumerate(clocks, start=1):
        figures[f"part {k}"] = seconds * per_step
    batch.close()
    return figures


@njit(nogil=True)
def _echo(go: handoff.Semaphore, done: handoff.Semaphore, stop: np.ndarray) -> None:
    while True:
        handoff.wait(go)
        if stop[0]:
            return
        handoff.post(done)


def hand_over(pause_s: float, count: int) -> dict[str, float]:
    """Microseconds per round trip of a thread pool and of the compiled hand-over, each hand-over
    after ``pause_s`` of the calling thread sleeping (0: back to back)."""
    pool = ThreadPoolExecutor(1)
    go, done, stop = handoff.new_semaphore(), handoff.new_semaphore(), np.zeros(1, bool)
    post, wait = Specialized(handoff.post), Specialized(handoff.wait)  # as the batch calls them
    echo = threading.Thread(target=_echo, args=(go, done, stop))
    echo.start()
    kinds = {"thread pool": lambda: pool.submit(int).result(),
             "compiled": lambda: (post(go), wait(done))}
    spent = {}
    for name, trip in kinds.items():
        trip()  # compiled, the threads started
        total = 0.0
        for _ in range(count):
            if pause_s:
                time.sleep(pause_s)
            start = time.perf_counter()
            trip()
            total += time.perf_counter() - start
        spent[name] = 1e6 * total / count
    stop[0] = True
    post(go)
    echo.join()
    pool.shutdown()
    return spent


def restarts(num_envs: int, steps: int, count: int) -> tuple[float, float]:
    """Restarts per step of a one-thread batch of ``num_envs`` over ``steps`` random-action
    steps, and the calling thread's CPU microseconds per restart over ``count`` restarts."""
    batch = suite.load_batch("usv", "path_planning", num_envs, seeds=0, threads=1)
    rng = np.random.default_rng(0)
    batch.reset()
    begun = sum(int(np.count_nonzero(batch.step(rng.integers(5, size=num_envs)).first()))
                for _ in range(steps))
    envs = [np.array([i % num_envs]) for i in range(count)]
    for ids in envs[:100]:  # compiled, the A* cache warm
        batch.core.reset(ids, batch.random, batch._parts)
    start = time.thread_time()
    for ids in envs:
        batch.core.reset(ids, batch.random, batch._parts)
    return begun / steps, 1e6 * (time.thread_time() - start) / count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--envs", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--steps", type=int, default=600)
    args = parser.parse_args()
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"1. Python's lock: a Python loop beside a running kernel (N = {args.envs[-1]}) keeps "
          f"{lock_check(args.envs[-1], args.seconds):.0%} of its rate alone (0% if the kernel "
          f"held the lock; 50% when the two share one core)")
    (one, alone), (many, beside) = (cores_granted(t, args.seconds) for t in (1, args.threads))
    print(f"2. cores granted: 1 thread {one:.2f}, {args.threads} threads {many:.2f} CPU s per "
          f"wall s (a free machine: 1.00 and {args.threads:.2f}); each core's speed with "
          f"{args.threads} busy: {beside / alone:.2f} of one busy alone (a host that clocks "
          f"a lone core higher gives T threads at most {args.threads} x that)")
    print("3. critical path, CPU us per step (thread clocks):")
    print("| N | threads | serial (calling thread) | part 0 (calling thread) | other threads "
          "(kernel and polls) | CPU / step | wall / step | cores used | x 1 thread at most "
          "(calling thread's work) | x 1 thread, wall (measured) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    bases, handing = {}, {}
    for n in args.envs:
        base = bases[n] = critical_path(n, 1, args.steps)
        for t in (1, args.threads):
            f = base if t == 1 else critical_path(n, t, args.steps)
            handing[n] = f["hand-over"]
            others = [f[key] for key in f if key.startswith("part ") and key != "part 0"]
            bound = base["cpu"] / (f["serial"] + f["part 0"])
            print(f"| {n} | {t} | {f['serial']:.0f} | {f['part 0']:.0f} | "
                  f"{', '.join(f'{v:.0f}' for v in others) or '-'} | {f['cpu']:.0f} | "
                  f"{f['wall']:.0f} | {f['cpu'] / f['wall']:.2f} | {bound:.2f} | "
                  f"{base['wall'] / f['wall']:.2f} |")
    print("4. hand-over, us per round trip to a second thread and back:")
    for pause, label in ((0.0, "back to back (the other thread polling)"),
                         (1e-3, "after 1 ms (the other thread asleep)")):
        trips = hand_over(pause, 2000 if pause else 20000)
        print(f"   {label}: " + ", ".join(f"{name} {us:.1f}" for name, us in trips.items()))
    print("5. restarts (1 thread): " + "; ".join(
        "N = {}: {:.2f} a step, {:.1f} us each".format(n, *restarts(n, args.steps, 5000))
        for n in args.envs))
    print("6. many cores, extrapolated from part 3 (not measured): x 1 thread at most")
    for n, base in bases.items():
        serial, kernels, each = base["serial"], base["part 0"], handing[n]
        bounds = {t: (serial + kernels) / (serial + kernels / t + (t - 1) * each)
                  for t in (4, 16, 64) if t <= n}
        print(f"   N = {n} (S {serial:.0f} us, K {kernels:.0f} us, H {each:.1f} us): "
              + ", ".join(f"T = {t} {bound:.1f}" for t, bound in bounds.items()))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
