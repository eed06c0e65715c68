"""Write a benchmark's table into the README or the manual's page that holds it, between its
markers, so the speed tables come from a run and are never typed in by hand.

A table named ``NAME`` lives between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``, in
``README.md`` or a page under ``docs/``; every file that holds it is written.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def pages(root: Path = ROOT) -> list[Path]:
    """The files that may hold a table: the README and every page of the manual."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def write_table(name: str, lines: list[str], files: list[Path] | None = None) -> None:
    """Replace the block ``name`` with ``lines`` (atomically) in every one of ``files``
    (default: `pages`) that holds it; ValueError if none does."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    holding = [f for f in (pages() if files is None else files)
               if start in (text := f.read_text()) and end in text]
    if not holding:
        raise ValueError(f"no file holds a block {start} ... {end}")
    for path in holding:
        head, rest = path.read_text().split(start, 1)
        _, tail = rest.split(end, 1)
        updated = head + start + "\n" + "\n".join(lines) + "\n" + end + tail
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        with os.fdopen(fd, "w") as handle:
            handle.write(updated)
        os.replace(tmp, path)
