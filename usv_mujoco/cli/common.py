"""What every subcommand shares: argument types and checks, and interrupts (SIGINT, SIGTERM)
raised as `Interrupted` so that work in progress is saved."""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from collections.abc import Iterator

from usv_mujoco.suite.batch import SEED_MAX

SEED = (0, SEED_MAX)
"""The range of every ``--seed``."""


def comma_list(text: str) -> list[str]:
    """A comma-separated list of names (at least one)."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError("give at least one name")
    return names


def check_args(args: argparse.Namespace, **ranges: tuple[int, int | None]) -> None:
    """Raise ValueError naming the flag of the first ``name=(low, high)`` argument out of range.

    Arguments left at None (their default) are not checked; ``high`` None means no upper bound.
    """
    for name, (low, high) in ranges.items():
        value = getattr(args, name)
        if value is None or low <= value and (high is None or value <= high):
            continue
        flag = "--" + name.replace("_", "-")
        if high == SEED_MAX:
            raise ValueError(f"{flag} must be from 0 to {SEED_MAX} (2**32 - 1), got {value}")
        bound = f">= {low}" if high is None else f"from {low} to {high}"
        raise ValueError(f"{flag} must be {bound}, got {value}")


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signal_of(exc: BaseException | None) -> int:
    """The signal behind an interrupt: the `Interrupted` in its chain, else SIGINT."""
    while exc is not None:
        if isinstance(exc, Interrupted):
            return exc.signum
        exc = exc.__cause__ or exc.__context__
    return signal.SIGINT


@contextlib.contextmanager
def interrupts_raise() -> Iterator[None]:
    """While the block runs, SIGINT and SIGTERM raise `Interrupted` in the main thread.

    SIGTERM (what ``kill``, batch schedulers and service managers send) then takes the same
    path as Ctrl-C: a training run checkpoints before it stops. The previous handlers come back
    afterwards. Outside the main thread (where Python delivers no signals) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)
