"""The ``usv-mujoco`` command: train, evaluate, reproduce, replay, sweep.

One module per subcommand; each adds its parser and runs it, importing the experiments it
needs only when it runs (``usv-mujoco --help`` loads no torch). Errors from bad input
(``ValueError``, missing files, bad checkpoints or policies, an output directory in use, a
place that cannot be read or written) become one line on stderr and exit status 2, without a
traceback. SIGINT and SIGTERM stop a command the same way: what it saved is kept, one line on
stderr says what that is and how to continue, and the exit status is 128 + the signal number
(130, 143).
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence

from agents.checkpoint import CheckpointError
from usv_mujoco.cli import evaluate, replay, reproduce, sweep, train
from usv_mujoco.cli.common import interrupts_raise, signal_of
from usv_mujoco.io import DirectoryInUseError

SUBCOMMANDS = (train, evaluate, reproduce, replay, sweep)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="usv-mujoco", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for module in SUBCOMMANDS:
        module.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    prefix = f"usv-mujoco {args.command}"
    try:
        with interrupts_raise():
            return args.run(args)
    except (ValueError, FileNotFoundError, FileExistsError, CheckpointError,
            DirectoryInUseError) as exc:
        print(f"{prefix}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a place that cannot be read or written
        where = f": {exc.filename}" if exc.filename else ""
        print(f"{prefix}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        signum = signal_of(exc)
        print(f"{prefix}: interrupted by {signal.Signals(signum).name}; "
              f"{args.interrupted(args, exc)}", file=sys.stderr)
        return 128 + signum
