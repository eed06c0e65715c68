"""What every subcommand shares: argument types and the default worker count."""

from __future__ import annotations

import argparse
import os


def comma_list(text: str) -> list[str]:
    """A comma-separated list of names (at least one)."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError("give at least one name")
    return names


def default_workers() -> int:
    """All cores of this machine (the default of every ``--workers``)."""
    return os.cpu_count() or 1
