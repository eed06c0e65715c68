"""Write a benchmark's table into the README between its markers, so the README's speed tables
come from a run and are never typed in by hand.

A table named ``NAME`` lives between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def write_table(name: str, lines: list[str], readme: Path = README) -> None:
    """Replace the block ``name`` of ``readme`` with ``lines`` (atomically)."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = readme.read_text()
    if start not in text or end not in text:
        raise ValueError(f"{readme} has no block {start} ... {end}")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    updated = head + start + "\n" + "\n".join(lines) + "\n" + end + tail
    fd, tmp = tempfile.mkstemp(dir=readme.parent, prefix=".README.")
    with os.fdopen(fd, "w") as handle:
        handle.write(updated)
    os.replace(tmp, readme)
