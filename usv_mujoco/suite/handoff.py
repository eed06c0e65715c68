"""`Crew`: the threads of a batch's sub-batches, each waiting and stepping in compiled code.

Sub-batch k > 0 of a batch on T threads has a thread of its own that runs `serve`: a compiled
loop that never takes Python's lock. It waits on a semaphore, runs `control_step` on the orders
the calling thread left it (courses, active environments, substeps), posts its status on a
second semaphore and waits again, looking for the next post for a fraction of a millisecond
before it sleeps (`POLLS`). Handing a step over and collecting it costs about a microsecond
of C (POSIX's ``pthread`` mutex and condition variable, bound for numba like MuJoCo's
``mj_step``), where a Python thread pool costs tens: its futures, each thread taking Python's
lock to run its share of the step's Python, and waking threads that sleep. The calling thread
does all the Python (scene draws, sensor noise) and steps sub-batch 0 itself.

A thread serves one sub-batch's kernel arguments, held in one object (its records, physics
and arrays: `usv_mujoco.suite.arguments.hold`), which stays the same from step to step; when
it is made anew (a new episode's weather widened its rows) the thread is replaced. Where the C
library has no ``pthread`` functions (Windows), `AVAILABLE` is False and a batch steps its
sub-batches one after another on the calling thread.
"""

from __future__ import annotations

import ctypes
import os
import threading
import weakref
from typing import NamedTuple

import numpy as np
from numba import njit, types

from usv_mujoco.suite.arguments import HeldArguments
from usv_mujoco.suite.core import control_step
from usv_mujoco.vessel.native import Specialized, c_function

_PTHREAD = {
    "pthread_mutex_init": types.intc(types.uintp, types.uintp),
    "pthread_cond_init": types.intc(types.uintp, types.uintp),
    "pthread_mutex_lock": types.intc(types.uintp),
    "pthread_mutex_trylock": types.intc(types.uintp),
    "pthread_mutex_unlock": types.intc(types.uintp),
    "pthread_cond_signal": types.intc(types.uintp),
    "pthread_cond_wait": types.intc(types.uintp, types.uintp),
}
"""The C functions a semaphore needs, with their numba signatures (pointers as integers)."""


def _c_library() -> ctypes.CDLL | None:
    try:
        library = ctypes.CDLL(None)  # the process's own symbols: the C library's among them
        return library if all(hasattr(library, name) for name in _PTHREAD) else None
    except (OSError, TypeError):  # Windows: no POSIX C library
        return None


_LIBRARY = _c_library()
AVAILABLE = _LIBRARY is not None
"""Whether sub-batches can step on threads of their own here (POSIX threads: Linux, macOS)."""
if AVAILABLE:
    _C = {name: c_function(name, ctypes.cast(getattr(_LIBRARY, name), ctypes.c_void_p).value,
                           signature) for name, signature in _PTHREAD.items()}
    mutex_init, cond_init = _C["pthread_mutex_init"], _C["pthread_cond_init"]
    mutex_lock, mutex_unlock = _C["pthread_mutex_lock"], _C["pthread_mutex_unlock"]
    mutex_trylock = _C["pthread_mutex_trylock"]
    cond_signal, cond_wait = _C["pthread_cond_signal"], _C["pthread_cond_wait"]

POLLS = 20_000
"""How many times a waiter looks for a post before it sleeps: a fraction of a millisecond, longer
than a step's hand-over, shorter than the 1 ms pause after which `benchmarks/threads.py` finds
the other thread asleep. A round trip to a sleeping thread costs tens of microseconds on a
virtual machine's idle core, one within the polls about one (`benchmarks/threads.py`, part 4)."""
_SYNC_BYTES = 128
"""Bytes kept for a ``pthread_mutex_t`` and for a ``pthread_cond_t`` (40 and 48 on Linux, 64
and 48 on macOS)."""


class Semaphore(NamedTuple):
    """A counting semaphore: a mutex and a condition variable guarding a count."""

    mutex: int
    """The ``pthread_mutex_t``'s address."""
    cond: int
    """The ``pthread_cond_t``'s address."""
    count: np.ndarray
    """The posts not yet waited for (1,)."""
    memory: np.ndarray
    """The bytes the mutex and the condition variable live in (held with the addresses)."""


@njit(cache=True, nogil=True)
def _initialize(semaphore: Semaphore) -> int:
    return mutex_init(semaphore.mutex, 0) | cond_init(semaphore.cond, 0)


@njit(cache=True, nogil=True)
def post(semaphore: Semaphore) -> None:
    """Count one post and wake a waiter."""
    mutex_lock(semaphore.mutex)
    semaphore.count[0] += 1
    cond_signal(semaphore.cond)
    mutex_unlock(semaphore.mutex)


@njit(cache=True, nogil=True)
def wait(semaphore: Semaphore) -> None:
    """Wait for a post, and take it: look for one `POLLS` times, then sleep until one comes."""
    for _ in range(POLLS):
        if mutex_trylock(semaphore.mutex) == 0:
            if semaphore.count[0] > 0:
                semaphore.count[0] -= 1
                mutex_unlock(semaphore.mutex)
                return
            mutex_unlock(semaphore.mutex)
    mutex_lock(semaphore.mutex)
    while semaphore.count[0] == 0:  # the C call may change the count: read anew each time
        cond_wait(semaphore.cond, semaphore.mutex)
    semaphore.count[0] -= 1
    mutex_unlock(semaphore.mutex)


class Orders(NamedTuple):
    """What the calling thread leaves a sub-batch's thread before posting it a step."""

    courses: np.ndarray
    """The commanded courses (n,) (rad)."""
    active: np.ndarray
    """Which environments step (n,)."""
    substeps: np.ndarray
    """Physics substeps of the control step (1,)."""
    stop: np.ndarray
    """True: end the thread instead of stepping (1,)."""
    status: np.ndarray
    """The step's `control_step` status, once done (1,)."""


@njit(cache=True, nogil=True)
def serve(held: HeldArguments, orders: Orders, go: Semaphore, done: Semaphore) -> None:
    """A sub-batch thread's life: wait on ``go``, step ``orders`` (`control_step` of what
    ``held`` holds, taken out once), post ``done``; until ``orders.stop``."""
    records, physics, arrays = held.records, held.physics, held.arrays
    while True:
        wait(go)
        if orders.stop[0]:
            return
        orders.status[0] = control_step(records, physics, arrays, orders.substeps[0],
                                        orders.courses, orders.active)
        post(done)


_post, _wait = Specialized(post), Specialized(wait)


def new_semaphore() -> Semaphore:
    """A semaphore whose count is 0."""
    memory = np.zeros(2 * _SYNC_BYTES, np.uint8)
    address = memory.ctypes.data
    semaphore = Semaphore(address, address + _SYNC_BYTES, np.zeros(1, np.int64), memory)
    if _initialize(semaphore) != 0:
        raise OSError("pthread_mutex_init or pthread_cond_init failed")
    return semaphore


class _Worker:
    """One sub-batch's thread, serving one sub-batch's held kernel arguments."""

    def __init__(self, held: HeldArguments, size: int, name: str) -> None:
        self.held = held
        self.orders = Orders(np.zeros(size), np.zeros(size, bool), np.zeros(1, np.int64),
                             np.zeros(1, bool), np.zeros(1, np.int64))
        self.go, self.done = new_semaphore(), new_semaphore()
        self.thread = threading.Thread(target=serve, name=name, daemon=True,
                                       args=(held, self.orders, self.go, self.done))
        self.thread.start()

    def stop(self) -> None:
        self.orders.stop[0] = True
        _post(self.go)
        self.thread.join()


class Crew:
    """The threads of sub-batches 1 .. T - 1, started on first use (and anew in a forked
    process, which has none of its parent's threads); ended by `close` or when the crew is
    collected."""

    def __init__(self) -> None:
        self._workers: dict[int, _Worker] = {}
        self._pid = os.getpid()
        weakref.finalize(self, _stop_all, self._workers)

    def start(self, part: int, held: HeldArguments, substeps: int, courses: np.ndarray,
              active: np.ndarray) -> None:
        """Hand sub-batch ``part`` its control step: `step_held` of ``held`` towards
        ``courses`` (n,) (rad) for the ``active`` (n,)."""
        if os.getpid() != self._pid:
            self._workers.clear()
            self._pid = os.getpid()
        worker = self._workers.get(part)
        if worker is None or worker.held is not held:
            if worker is not None:
                worker.stop()
            worker = _Worker(held, len(courses), f"usv-batch-{part}")
            self._workers[part] = worker
        worker.orders.courses[:] = courses
        worker.orders.active[:] = active
        worker.orders.substeps[0] = substeps
        _post(worker.go)

    def finish(self, part: int) -> int:
        """Wait for sub-batch ``part``'s step; its status."""
        worker = self._workers[part]
        _wait(worker.done)
        return int(worker.orders.status[0])

    def close(self) -> None:
        """End every thread (a later `start` makes them anew)."""
        _stop_all(self._workers)


def _stop_all(workers: dict[int, _Worker]) -> None:
    for worker in workers.values():
        worker.stop()
    workers.clear()
