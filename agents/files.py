"""Crash-safe files: atomic writes and checked reads (standard library only).

A write goes to a temporary file in the target's directory (created if missing), is flushed and
fsynced, and is then ``os.replace``-d over the target, so readers (and a run killed mid-write)
only ever see the old or the new file. Bad targets fail with one clear error naming the path:
``ValueError`` for a directory that cannot be made, a target that is a directory or another
non-regular file (a device or named pipe would be replaced by the rename), or a place that
cannot be written.

Reads (`read_bytes`, `open_regular`) open only regular files, never following a link, up to a
size bound, and name the file in every error: a named pipe would block, a device or a sparse
file would be read without end, a link may point anywhere.

This is the one home of these primitives: the learners' checkpoints and saved policies use it,
and so does `usv_mujoco.io`, which builds the simulator's output directories and JSON files on
it. It imports nothing but the standard library, so the simulator's bottom layer can use it
without torch.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
from collections.abc import Callable
from pathlib import Path
from typing import IO

TEMPORARY = re.compile(r"^\..+\.[0-9a-f]{16}\.tmp$")
"""Names of the atomic writer's temporary files: ``.<target>.<16 hex digits>.tmp``."""


def temporary_path(path: Path) -> Path:
    """A fresh temporary file name next to ``path`` (matching `TEMPORARY`)."""
    return path.parent / f".{path.name}.{secrets.token_hex(8)}.tmp"


def file_kind(mode: int) -> str:
    """What kind of file an ``st_mode`` describes, for errors (``"named pipe"``, ...)."""
    kinds = ((stat.S_ISDIR, "directory"), (stat.S_ISLNK, "symbolic link"),
             (stat.S_ISFIFO, "named pipe"), (stat.S_ISCHR, "character device"),
             (stat.S_ISBLK, "block device"), (stat.S_ISSOCK, "socket"))
    return next((name for test, name in kinds if test(mode)), "special file")


def make_dir(path: str | os.PathLike[str]) -> Path:
    """Create directory ``path`` (and its parents) if needed; a clear ValueError otherwise."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"cannot use {path} as a directory: it is a file")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        blocker = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
        reason = f"{blocker} is not a directory" if blocker else err.strerror
        raise ValueError(f"cannot create directory {path}: {reason}") from None
    return path


def _check_writable(path: Path) -> Path:
    """``path`` if its (existing) directory can take a file there; ValueError otherwise."""
    with contextlib.suppress(FileNotFoundError):  # absent (or a dangling link): written anew
        mode = path.stat().st_mode
        if not stat.S_ISREG(mode):
            raise ValueError(f"cannot write {path}: it is a {file_kind(mode)}, not a regular "
                             f"file")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise ValueError(f"cannot write {path}: directory {path.parent} is not writable")
    return path


def check_target(path: str | os.PathLike[str]) -> Path:
    """``path`` as a `Path` if a file can be written there now; raises a clear error otherwise.

    Creates nothing lasting, so its directory must exist (FileNotFoundError otherwise). Besides
    the permissions it creates (and removes) a probe file next to ``path``: that is the only
    test a read-only file system, or a place even root cannot write, cannot pass.
    """
    path = Path(path)
    if not path.parent.exists():
        raise FileNotFoundError(f"cannot write {path}: directory {path.parent} does not exist")
    if not path.parent.is_dir():
        raise ValueError(f"cannot write {path}: {path.parent} is not a directory")
    _check_writable(path)
    probe = temporary_path(path)
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as err:
        raise ValueError(f"cannot write {path}: {err.strerror}") from None
    probe.unlink()
    return path


def os_error_in(exc: BaseException | None) -> OSError | None:
    """The OSError behind ``exc``: itself, or the first in its chain (a writer such as
    ``torch.save`` turns a full disk's OSError into a RuntimeError of its own)."""
    while exc is not None:
        if isinstance(exc, OSError):
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(file)`` on a temporary file next to ``path``, then rename it to ``path``.

    On failure the temporary file is removed; an OSError behind the failure (also one a writer
    wrapped in its own exception) becomes a ValueError naming ``path``, or, where the OS named
    no file (a full disk at write or fsync), an OSError whose ``filename`` is ``path``."""
    path = Path(path)
    make_dir(path.parent)
    _check_writable(path)
    tmp_path = temporary_path(path)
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
        cause = os_error_in(err)
        if cause is None:
            raise
        if cause.filename is not None:
            raise ValueError(f"cannot write {path}: {cause.strerror}") from err
        # A write or fsync that failed (a full disk) names no file: name the one being written.
        raise OSError(cause.errno, cause.strerror or str(cause), os.fspath(path)) from err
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


def read_bytes(path: str | os.PathLike[str], limit: int) -> bytes:
    """The bytes of regular file ``path`` if it holds at most ``limit``; a ValueError naming it
    otherwise (a link, a named pipe, a device, a file too large), FileNotFoundError if absent.
    """
    with open_regular(path, limit) as file:
        data = file.read(limit + 1)
    if len(data) > limit:  # it grew since
        raise ValueError(f"{path} holds more than {limit} bytes, the most accepted")
    return data


def open_regular(path: str | os.PathLike[str], limit: int | None) -> IO[bytes]:
    """``path`` opened for reading, checked to be a regular file (of at most ``limit`` bytes).

    The type and size are checked before it is opened (opening a pipe blocks, reading a device
    never ends) and again on the descriptor, which never follows a link.
    """
    path = Path(path)
    _check_readable(path, os.lstat(path), limit)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_BINARY", 0))
    except OSError as err:
        raise ValueError(f"cannot read {path}: {err.strerror}") from None
    file = os.fdopen(fd, "rb")
    try:
        _check_readable(path, os.fstat(fd), limit)  # the file opened is the one checked
    except ValueError:
        file.close()
        raise
    return file


def _check_readable(path: Path, status: os.stat_result, limit: int | None) -> None:
    if not stat.S_ISREG(status.st_mode):
        raise ValueError(f"cannot read {path}: it is a {file_kind(status.st_mode)}, not a "
                         f"regular file")
    if limit is not None and status.st_size > limit:
        raise ValueError(f"{path} is {status.st_size} bytes, more than the {limit} accepted")
