"""Atomic writes for replays: a temporary file in the target's directory, renamed into place.

An existing file at the target is only replaced once the new one is complete; a failed write
leaves it as it was and removes the temporary file. Bad targets fail early with one clear
error naming the path: ``FileNotFoundError`` for a missing directory, ``ValueError`` for a
parent that is not a directory, a target that is a directory, or a place that cannot be written.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO

from agents import checkpoint


def check_target(path: str | os.PathLike[str]) -> Path:
    """``path`` as a `Path` if a file can be written there; raises a clear error otherwise."""
    path = Path(path)
    parent = path.parent
    if not parent.exists():
        raise FileNotFoundError(f"cannot write {path}: directory {parent} does not exist")
    if not parent.is_dir():
        raise ValueError(f"cannot write {path}: {parent} is not a directory")
    if path.is_dir():
        raise ValueError(f"cannot write {path}: it is a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"cannot write {path}: directory {parent} is not writable")
    return path


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(file)`` on a temporary file next to ``path``, then rename it to ``path``."""
    path = check_target(path)
    try:
        checkpoint.atomic_write(path, write)
    except OSError as err:
        if err.filename is None:  # raised while writing the content, not by the file system
            raise
        raise ValueError(f"cannot write {path}: {err.strerror}") from err
    return path
