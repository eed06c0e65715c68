"""Crash-safe files: atomic writes and checkpoints that fail with one clear error.

A write goes to a temporary file in the target's directory, is flushed and fsynced, and then
``os.replace``-d over the target, so readers (and a run killed mid-write) only ever see the old
or the new file, never half of one. A target that exists and is not a regular file (a device,
a named pipe) is refused: the rename would replace it. `read_file` reads only regular files,
never through a link, up to a size bound.

Checkpoints are loaded with ``torch.load(..., weights_only=True)``: they may hold tensors,
dicts, lists, tuples, strings and numbers, but no arbitrary pickled objects. A file that holds
one is refused with an error naming the object, never with torch's advice to retry with
``weights_only=False`` (which would run whatever code the file carries).
"""

from __future__ import annotations

import os
import pickle
import re
import secrets
import stat
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable, or does not fit what it is loaded into."""

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        super().__init__(f"checkpoint {os.fspath(path)}: {problem}")
        self.path = Path(path)
        self.problem = problem


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None]) -> None:
    """Call ``write(file)`` on a temporary file next to ``path``, then rename it to ``path``.

    torch is imported only by the checkpoint functions, so plain file writers can use this
    without loading it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists() and not path.is_file():
        raise ValueError(f"cannot write {path}: it exists and is not a regular file")
    tmp_path = path.parent / f".{path.name}.{secrets.token_hex(8)}.tmp"
    # os.open (unlike mkstemp, which forces 0600) lets the umask set the permissions.
    fd = os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as tmp:
            write(tmp)
            tmp.flush()
            os.fsync(tmp.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    if hasattr(os, "O_DIRECTORY"):  # make the rename itself durable (POSIX only)
        dir_fd = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace ``path`` with ``data`` atomically."""
    atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Replace ``path`` with UTF-8 ``text`` atomically (for CSV / JSON outputs)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def read_file(path: str | os.PathLike[str], limit: int) -> bytes:
    """The bytes of regular file ``path`` if it holds at most ``limit``.

    Raises FileNotFoundError if it is absent, and ValueError saying why (without the path) for a
    link, a named pipe, a device or a file too large: type and size are checked before it is
    opened (a pipe would block, a device or a sparse file be read without end) and again on the
    descriptor, opened without following links.
    """
    _check_regular(os.lstat(path), limit)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_BINARY", 0))
    except OSError as err:
        raise ValueError(f"cannot be read ({err.strerror})") from None
    with os.fdopen(fd, "rb") as file:
        _check_regular(os.fstat(fd), limit)
        data = file.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"holds more than {limit} bytes, the most accepted")
    return data


def _check_regular(status: os.stat_result, limit: int) -> None:
    if stat.S_ISLNK(status.st_mode):
        raise ValueError("is a symbolic link: refused, it may point anywhere")
    if not stat.S_ISREG(status.st_mode):
        raise ValueError("is not a regular file (a named pipe, device or directory): refused")
    if status.st_size > limit:
        raise ValueError(f"is {status.st_size} bytes, more than the {limit} accepted")


def save_checkpoint(path: str | os.PathLike[str], state: dict[str, Any]) -> None:
    """``torch.save`` ``state`` to ``path`` atomically."""
    import torch

    atomic_write(path, lambda f: torch.save(state, f))


def load_checkpoint(
    path: str | os.PathLike[str], required_keys: Iterable[str] = ()
) -> dict[str, Any]:
    """Load a checkpoint dict, raising ``CheckpointError`` for any missing or damaged file."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "file does not exist")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for damaged files; report them all alike
        raise CheckpointError(path, describe_load_error(exc)) from exc
    if not isinstance(state, dict):
        raise CheckpointError(path, f"holds a {type(state).__name__}, expected a dict")
    missing = sorted(set(required_keys) - state.keys())
    if missing:
        raise CheckpointError(path, f"missing entries {missing}")
    return state


def describe_load_error(exc: Exception) -> str:
    """Why ``torch.load(..., weights_only=True)`` failed, in one line without torch's advice.

    A refused pickle names the object it holds; anything else is a damaged file, reported with
    the line of torch's message that says what it could not read.
    """
    text = str(exc).strip()
    if isinstance(exc, pickle.UnpicklingError) and text.startswith("Weights only load failed"):
        found = re.search(r"GLOBAL ([\w.]+)", text)
        if found:
            return (f"holds a pickled {found.group(1)}, not just tensors and plain data: "
                    "refused, since loading it could run arbitrary code")
        text = text.partition("WeightsUnpickler error:")[2].strip()  # after torch's advice
    first = text.splitlines()[0] if text else ""
    return f"cannot be read, it is truncated or corrupted ({type(exc).__name__}: {first})"
