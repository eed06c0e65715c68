"""Files: atomic writes, output-path checks, locked output directories and JSON.

A write goes to a temporary file in the target's directory, is flushed and fsynced, and is then
``os.replace``-d over the target, so readers (and a run killed mid-write) only ever see the old
or the new file. Bad targets fail before any work with one clear error naming the path:
``FileNotFoundError`` for a missing directory, ``ValueError`` for a parent that is not a
directory, a target that is a directory or another non-regular file (a device or named pipe
would be replaced by the rename), or a place that cannot be written.

Reads of the files a run keeps (`read_bytes`, `read_json`) open only regular files, never
following a link, up to a size bound, and name the file in every error: a named pipe would
block, a device or a sparse file would be read without end, a link may point anywhere.

A run that writes a whole directory (train, sweep, reproduce) holds its lock (`locked_directory`)
so that a second run into the same directory fails at once instead of silently mixing its files
with the first one's.

`agents` keeps its own atomic writer and checked reader for checkpoints and policies: it is a
library that never imports this package. Both name their temporary files alike, so
`locked_directory` cleans up after either.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import secrets
import shlex
import stat
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

LOCK_NAME = ".usv-mujoco.lock"
"""The lock file `locked_directory` holds in a directory while a run writes it."""
_TEMPORARY = re.compile(r"^\..+\.[0-9a-f]{16}\.tmp$")
"""Names of the atomic writers' temporary files: ``.<target>.<16 hex digits>.tmp``."""
MAX_JSON_BYTES = 64 * 2**20
"""The largest JSON file `read_json` reads (a full reproduction's largest, the per-episode
results, is a few MB)."""


class DirectoryInUseError(RuntimeError):
    """Another live process holds the lock of an output directory."""


def file_kind(mode: int) -> str:
    """What kind of file an ``st_mode`` describes, for errors (``"named pipe"``, ...)."""
    kinds = ((stat.S_ISDIR, "directory"), (stat.S_ISLNK, "symbolic link"),
             (stat.S_ISFIFO, "named pipe"), (stat.S_ISCHR, "character device"),
             (stat.S_ISBLK, "block device"), (stat.S_ISSOCK, "socket"))
    return next((name for test, name in kinds if test(mode)), "special file")


def _check_place(path: Path) -> Path:
    parent = path.parent
    if not parent.exists():
        raise FileNotFoundError(f"cannot write {path}: directory {parent} does not exist")
    if not parent.is_dir():
        raise ValueError(f"cannot write {path}: {parent} is not a directory")
    with contextlib.suppress(FileNotFoundError):  # absent (or a dangling link): written anew
        mode = path.stat().st_mode
        if not stat.S_ISREG(mode):
            raise ValueError(f"cannot write {path}: it is a {file_kind(mode)}, not a regular "
                             f"file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"cannot write {path}: directory {parent} is not writable")
    return path


def check_target(path: str | os.PathLike[str]) -> Path:
    """``path`` as a `Path` if a file can be written there; raises a clear error otherwise.

    Besides the permissions it creates (and removes) a probe file next to ``path``: that is the
    only test a read-only file system, or a place even root cannot write, cannot pass.
    """
    path = _check_place(Path(path))
    probe = path.parent / f".{path.name}.{secrets.token_hex(8)}.tmp"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as err:
        raise ValueError(f"cannot write {path}: {err.strerror}") from None
    probe.unlink()
    return path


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


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(file)`` on a temporary file next to ``path``, then rename it to ``path``."""
    path = _check_place(Path(path))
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


def read_bytes(path: str | os.PathLike[str], limit: int) -> bytes:
    """The bytes of regular file ``path`` if it holds at most ``limit``; a ValueError naming it
    otherwise (a link, a named pipe, a device, a file too large), FileNotFoundError if absent.
    """
    with _open_regular(path, limit) as file:
        data = file.read(limit + 1)
    if len(data) > limit:  # it grew since
        raise ValueError(f"{path} holds more than {limit} bytes, the most accepted")
    return data


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of regular file ``path``, read in blocks (errors as `read_bytes`)."""
    digest = hashlib.sha256()
    with _open_regular(path, None) as file:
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


def _open_regular(path: str | os.PathLike[str], limit: int | None) -> IO[bytes]:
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
    """Write ``data`` as indented JSON, atomically; the directory must exist."""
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
    """Delete the atomic writers' leftover temporary files in ``folder``; returns them.

    Only safe while no writer is at work there (the caller holds `locked_directory`).
    """
    if not folder.is_dir():
        return []
    removed = [p for p in folder.iterdir() if _TEMPORARY.match(p.name) and p.is_file()]
    for leftover in removed:
        leftover.unlink(missing_ok=True)
    return removed
