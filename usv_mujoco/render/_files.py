"""Atomic writes for replays: a temporary file in the target's directory, renamed into place.

An existing file at the target is only replaced once the new one is complete; a failed write
leaves it as it was and removes the temporary file. Bad targets fail early with one clear
error naming the path: ``FileNotFoundError`` for a missing directory, ``ValueError`` for a
parent that is not a directory, a target that is a directory, or a place that cannot be written.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import IO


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
    tmp_path = path.parent / f".{path.name}.{secrets.token_hex(8)}.tmp"
    try:
        # os.open (unlike mkstemp, which forces 0600) lets the umask set the permissions.
        fd = os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as err:
        raise ValueError(f"cannot write {path}: {err.strerror}") from err
    try:
        with os.fdopen(fd, "wb") as tmp:
            write(tmp)
            tmp.flush()
            os.fsync(tmp.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path
