"""The ``usv-mujoco`` command: train, evaluate, reproduce, replay, sweep.

One module per subcommand; each adds its parser and runs it, importing the experiments it
needs only when it runs (``usv-mujoco --help`` loads no torch). Errors from bad input
(``ValueError``, missing files, bad checkpoints or policies) become one line on stderr and exit
status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from agents.checkpoint import CheckpointError
from usv_mujoco.cli import evaluate, replay, reproduce, sweep, train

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
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError, FileExistsError, CheckpointError) as exc:
        print(f"usv-mujoco {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
