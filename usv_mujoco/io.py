"""Files: output directories, locks, digests and JSON, on `agents.files`' atomic primitives.

The primitives (atomic writes, output-path checks, checked reads of regular files) are
`agents.files`', re-exported here so that the package's modules find every file helper in one
place; see that module for their guarantees. This module adds what the simulator's runs need on
top of them.

A run that writes a whole directory (train, sweep, reproduce) holds its lock (`locked_directory`)
so that a second run into the same directory fails at once instead of silently mixing its files
with the first one's; while it holds it, temporary files of writes killed earlier are removed.

JSON reads (`read_json`) go through `read_bytes` and name the file in every error;
`json_field` checks one field of what was read.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shlex
import stat
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from agents.files import (
    TEMPORARY,
    atomic_write,
    atomic_write_bytes,
    atomic_write_text,
    check_target,
    file_kind,
    make_dir,
    open_regular,
    read_bytes,
)

LOCK_NAME = ".usv-mujoco.lock"
"""The lock file `locked_directory` holds in a directory while a run writes it."""
MAX_JSON_BYTES = 64 * 2**20
"""The largest JSON file `read_json` reads (a full reproduction's largest, the per-episode
results, is a few MB)."""


class DirectoryInUseError(RuntimeError):
    """Another live process holds the lock of an output directory."""


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of regular file ``path``, read in blocks (errors as `read_bytes`)."""
    digest = hashlib.sha256()
    with open_regular(path, None) as file:
        while block := file.read(2**20):
            digest.update(block)
    return digest.hexdigest()


def tree_sha256(directory: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of every regular file under ``directory`` with its relative path; a link or
    special file in it is a ValueError naming it."""
    directory = Path(directory)
    digest = hashlib.sha256()
    for folder, dirs, files in sorted(os.walk(directory)):
        for name in sorted(dirs + files):
            path = Path(folder) / name
            if name in dirs and not path.is_symlink():
                continue  # walked in turn; a linked one is refused by file_sha256
            entry = f"{path.relative_to(directory).as_posix()}\0{file_sha256(path)}\n"
            digest.update(entry.encode())
    return digest.hexdigest()


def read_json(path: str | os.PathLike[str], limit: int = MAX_JSON_BYTES) -> Any:
    """The JSON data in ``path`` (read by `read_bytes`); a ValueError naming the file if it is
    not valid JSON (or nests too deep to parse)."""
    data = read_bytes(path, limit)
    try:
        return json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError) as err:  # JSONDecodeError and UnicodeDecodeError
        reason = "it nests too deeply" if isinstance(err, RecursionError) else str(err)
        raise ValueError(f"{path} is not valid JSON ({reason})") from None


def json_field(source: str | os.PathLike[str], record: Any, key: str,
               accepted: Callable[[Any], bool], meaning: str) -> Any:
    """``record[key]`` if ``accepted(value)``; else one-line ValueError naming the file
    ``source``, the field and what it must be (``meaning``)."""
    if not isinstance(record, dict):
        raise ValueError(f"{source}: expected a JSON object holding {key!r}, got "
                         f"{_brief(record)}")
    if key not in record:
        raise ValueError(f"{source}: field {key!r} is missing (it must be {meaning})")
    value = record[key]
    if not accepted(value):
        raise ValueError(f"{source}: field {key!r} must be {meaning}, got {_brief(value)}")
    return value


def is_number(value: Any) -> bool:
    """Whether JSON ``value`` is a finite number (not a boolean)."""
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


def _brief(value: Any) -> str:
    """``repr(value)``, cut to one short line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def copy_tree(source: str | os.PathLike[str], target: str | os.PathLike[str],
              skip: Sequence[str] = ()) -> Path:
    """Copy directory ``source`` to a new ``target``, leaving out top-level names in ``skip``.

    Only directories and regular files are copied: a link (which would copy whatever it points
    to, from anywhere), ``source`` itself included, or any other special file is a ValueError
    naming it, before anything is copied.
    """
    source, target = Path(source), Path(target)
    mode = source.lstat().st_mode
    if not stat.S_ISDIR(mode):
        raise ValueError(f"cannot copy {source}: it is a {file_kind(mode)}, not a directory")
    entries = []
    for folder, dirs, files in os.walk(source):
        for name in (*dirs, *files):
            path = Path(folder) / name
            if path.parent == source and name in skip:
                continue
            mode = path.lstat().st_mode
            if not (stat.S_ISDIR(mode) or stat.S_ISREG(mode)):
                raise ValueError(f"cannot copy {source}: {path} is a {file_kind(mode)}; only "
                                 f"regular files and directories are copied")
            entries.append(path)
        dirs[:] = [d for d in dirs if not (Path(folder) == source and d in skip)]
    target.mkdir(parents=True)
    for path in entries:
        destination = target / path.relative_to(source)
        if path.is_dir():
            destination.mkdir()
        else:
            atomic_write_bytes(destination, read_bytes(path, path.stat().st_size))
    return target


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
    """Write ``data`` as indented JSON, atomically."""
    return atomic_write_text(path, dumps(data))


@contextlib.contextmanager
def locked_directory(path: str | os.PathLike[str], subdirs: Sequence[str] = ()) -> Iterator[Path]:
    """Create directory ``path`` and hold its lock while the block runs.

    The lock is an exclusive ``flock`` on ``path/.usv-mujoco.lock``, which records the holder's
    pid and command for the `DirectoryInUseError` a second writer gets at once. The kernel
    drops an flock when its process dies, even by SIGKILL, so a lock file left by a dead run
    never blocks: the next run takes it over. While the lock is held no other run writes here,
    so temporary files of writes killed earlier (in ``path`` and its ``subdirs``) are removed.
    POSIX only (``fcntl``); on network file systems the lock is as good as their ``flock``.
    """
    path = make_dir(path)
    lock = path / LOCK_NAME
    fd = _acquire(lock)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()}: {shlex.join(sys.argv)}\n".encode())
        for folder in (path, *(path / name for name in subdirs)):
            _remove_temporaries(folder)
        yield path
    finally:
        lock.unlink(missing_ok=True)  # still holding it: see _acquire for why this is safe
        os.close(fd)


def check_free(path: str | os.PathLike[str]) -> None:
    """Raise `DirectoryInUseError` if a run holds directory ``path``'s lock now; creates
    nothing, so a command that locks several directories can check them all before it makes
    any (`locked_directory` still takes each lock: a run that starts in between is refused
    there)."""
    import fcntl

    lock = Path(path) / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:  # absent, or not a file `_acquire` would take: it says why
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
        raise DirectoryInUseError(
            f"{lock.parent} is in use by another run ({holder or 'pid unknown: starting'});"
            " wait for it to finish or use another output directory") from None
    finally:
        os.close(fd)


def _acquire(lock: Path) -> int:
    """A descriptor of the file at ``lock``, exclusively flocked; DirectoryInUseError if held.

    A lock that is not a regular file is refused, never opened: a link would let the pid line
    truncate whatever it points to.
    """
    import fcntl

    while True:
        with contextlib.suppress(FileNotFoundError):
            mode = os.lstat(lock).st_mode
            if not stat.S_ISREG(mode):
                raise ValueError(f"cannot lock {lock.parent}: {lock} is a {file_kind(mode)}, "
                                 f"not a regular file; remove it")
        try:  # O_NOFOLLOW: a link put there since is refused too
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as err:
            raise ValueError(f"cannot write in {lock.parent}: {err.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
            os.close(fd)
            raise DirectoryInUseError(
                f"{lock.parent} is in use by another run ({holder or 'pid unknown: starting'});"
                " wait for it to finish or use another output directory"
            ) from None
        # The previous holder unlinks the file before it unlocks; if that happened between our
        # open and our flock, we hold a file nobody else can see: retry with the current one.
        with contextlib.suppress(FileNotFoundError):
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                return fd
        os.close(fd)


def _remove_temporaries(folder: Path) -> list[Path]:
    """Delete the atomic writer's leftover temporary files in ``folder``; returns them.

    Only safe while no writer is at work there (the caller holds `locked_directory`).
    """
    if not folder.is_dir():
        return []
    removed = [p for p in folder.iterdir() if TEMPORARY.match(p.name) and p.is_file()]
    for leftover in removed:
        leftover.unlink(missing_ok=True)
    return removed


__all__ = ["LOCK_NAME", "MAX_JSON_BYTES", "TEMPORARY", "DirectoryInUseError", "atomic_write",
           "atomic_write_bytes", "atomic_write_text", "check_target", "copy_tree", "dumps",
           "file_kind", "file_sha256", "is_number", "json_field", "json_safe", "locked_directory",
           "make_dir", "open_regular", "read_bytes", "read_json", "tree_sha256", "write_json"]
