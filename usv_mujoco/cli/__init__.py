"""The ``usv-mujoco`` command: train, evaluate, reproduce, replay, sweep, baselines.

One module per subcommand; each adds its parser (a description, an example, help on every
option, the defaults shown) and runs it, importing the experiments it needs only when it runs
(``usv-mujoco --help`` loads no torch). Errors from bad input (``ValueError``, missing files,
bad checkpoints or policies, an output directory in use, a place that cannot be read or
written, a full disk) become one line on stderr and exit status 2, without a traceback; so do
the parser's own errors. SIGINT and SIGTERM stop a command the same way: what it saved is
kept, one line on stderr says what that is and how to continue, and the exit status is
128 + the signal number (130, 143).
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence

from agents.checkpoint import CheckpointError
from agents.files import os_error_in
from usv_mujoco.cli import baselines, evaluate, replay, reproduce, sweep, train
from usv_mujoco.cli.common import (
    Parser,
    example,
    interrupts_raise,
    signal_of,
)
from usv_mujoco.io import DirectoryInUseError

SUBCOMMANDS = (train, evaluate, reproduce, replay, sweep, baselines)
DESCRIPTION = """\
A MuJoCo simulator and RL suite for unmanned surface vessel path planning: train the paper's
methods, evaluate them on the same seeded scenes, reproduce the paper's tables and figures,
write HTML replays, sweep the vessel's parameters, and score SB3's and CleanRL's learners.

Bad input is one line on stderr and exit status 2, checked before any work is done.
'usv-mujoco COMMAND --help' describes each command."""


def build_parser() -> Parser:
    """The parser of every subcommand."""
    parser = Parser(prog="usv-mujoco", description=DESCRIPTION, epilog=example(
        "usv-mujoco evaluate --episodes 100", "usv-mujoco reproduce --out report"))
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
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
    except KeyboardInterrupt as exc:
        signum = signal_of(exc)
        print(f"{prefix}: interrupted by {signal.Signals(signum).name}; "
              f"{args.interrupted(args, exc)}", file=sys.stderr)
        return 128 + signum
    except Exception as exc:
        cause = os_error_in(exc)  # a place that cannot be read or written, a full disk
        if cause is None:
            raise
        where = cause.filename
        print(f"{prefix}: error: {cause.strerror or cause}{f': {where}' if where else ''}",
              file=sys.stderr)
        return 2
