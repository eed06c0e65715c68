"""Crash-safe files: atomic writes and checkpoints that fail with one clear error.

A write goes to a temporary file in the target's directory, is flushed and fsynced, and then
``os.replace``-d over the target, so readers (and a run killed mid-write) only ever see the old
or the new file, never half of one.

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
