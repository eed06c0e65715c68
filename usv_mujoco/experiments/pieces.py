"""A resumable record of finished pieces of work, so that a rerun reuses what is done.

Each piece is stored by name in one JSON file with the settings that produced it, its result and
its wall time; a piece reruns when its settings changed or one of its output files is missing.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from usv_mujoco.io import atomic_write_text


class Pieces:
    """Finished pieces of a run, keyed by name, with the settings that made them."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.done: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
        self.walls: dict[str, tuple[float, bool]] = {}
        """Wall time (s) and whether it was reused, of every piece run or reused so far."""

    def run(self, name: str, settings: dict[str, Any], outputs: list[Path],
            make: Callable[[], Any], label: str | None = None) -> Any:
        """The result of piece ``name``; reruns it if its settings or outputs changed.

        ``label`` names the piece in `walls` (default: ``name``).
        """
        if self.finished(name, settings, outputs, label):
            return self.done[name].get("result")
        start = time.perf_counter()
        result = make()
        self.record(name, settings, result, time.perf_counter() - start, label)
        return result

    def finished(self, name: str, settings: dict[str, Any], outputs: list[Path],
                 label: str | None = None) -> bool:
        """Whether piece ``name`` is done with these settings and outputs (then it counts as
        reused in `walls`)."""
        entry = self.done.get(name)
        if entry and entry["settings"] == settings and all(p.exists() for p in outputs):
            self.walls[label or name] = (entry["wall_s"], True)
            return True
        return False

    def record(self, name: str, settings: dict[str, Any], result: Any, wall_s: float,
               label: str | None = None) -> None:
        """Record piece ``name`` as finished (pieces made elsewhere, e.g. by worker jobs)."""
        self.done[name] = {"settings": settings, "wall_s": wall_s, "result": result}
        atomic_write_text(self.path, json.dumps(self.done, indent=2, sort_keys=True))
        self.walls[label or name] = (wall_s, False)
