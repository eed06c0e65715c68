"""Files: atomic writes, output-path checks and JSON, for every writer in the package.

A write goes to a temporary file in the target's directory, is flushed and fsynced, and is then
``os.replace``-d over the target, so readers (and a run killed mid-write) only ever see the old
or the new file. Bad targets fail before any work with one clear error naming the path:
``FileNotFoundError`` for a missing directory, ``ValueError`` for a parent that is not a
directory, a target that is a directory, or a place that cannot be written.

`agents` keeps its own atomic writer for checkpoints: it is a library that never imports this
package.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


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
        fd = os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0),
                     0o666)
        with os.fdopen(fd, "wb") as tmp:
            write(tmp)
            tmp.flush()
            os.fsync(tmp.fileno())
        os.replace(tmp_path, path)
    except BaseException as err:
        tmp_path.unlink(missing_ok=True)
        if isinstance(err, OSError) and err.filename is not None:
            raise ValueError(f"cannot write {path}: {err.strerror}") from err
        raise
    if hasattr(os, "O_DIRECTORY"):  # make the rename itself durable (POSIX only)
        dir_fd = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    return path


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Replace ``path`` with ``data`` atomically."""
    return atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Replace ``path`` with UTF-8 ``text`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def json_safe(value: Any) -> Any:
    """JSON data: tuples become lists, NaN and inf become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def dumps(data: Any) -> str:
    """Indented, key-sorted JSON text of ``data`` (NaN and inf as null)."""
    return json.dumps(json_safe(data), indent=2, sort_keys=True) + "\n"


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically; the directory must exist."""
    return atomic_write_text(path, dumps(data))
