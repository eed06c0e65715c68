"""A resumable record of finished pieces of work, so that a rerun reuses what is done.

Each piece is stored by name in one JSON file with the settings that produced it (including
the digests of what it used, e.g. the policies it evaluated), its result, its wall time and the
SHA-256 of each output file it made. A piece reruns when its settings changed, or when one of
its outputs is missing, does not read, or is not the file it made (damaged, or swapped for
another): a line on stderr says which, so a damaged output is remade instead of breaking every
rerun.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from usv_mujoco.io import (
    atomic_write_text,
    file_sha256,
    is_number,
    json_field,
    read_json,
    tree_sha256,
)

Settings = dict[str, object]
"""What a piece's result depends on (episodes, seeds, the profile's record, the digests of
the policies it used), as JSON data: it is compared as it is with the settings stored in
``pieces.json``."""
Result = object
"""A piece's result as JSON data (None for a piece whose results are its output files): a
caller turns it into its record (e.g. `records.TrainJob.from_json`)."""


@dataclasses.dataclass(frozen=True)
class Piece:
    """One finished piece as ``pieces.json`` records it."""

    settings: Settings
    """The settings that made it."""
    wall_s: float
    """Its wall time (s)."""
    result: Result
    """Its result, as JSON data."""
    outputs: dict[str, str] | None
    """SHA-256 of each output file by its path relative to the record's folder (None: recorded
    without them, so it is redone)."""

    def to_json(self) -> dict[str, object]:
        """The piece as JSON data (the outputs only where recorded)."""
        return {"settings": self.settings, "wall_s": self.wall_s, "result": self.result,
                **({} if self.outputs is None else {"outputs": self.outputs})}

    @classmethod
    def from_json(cls, data: Mapping) -> Piece:
        """The piece `to_json` wrote."""
        return cls(data["settings"], data["wall_s"], data.get("result"), data.get("outputs"))


class Pieces:
    """Finished pieces of a run, keyed by name, with the settings that made them."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.done: dict[str, Piece] = _load(path) if path.exists() else {}
        self.walls: dict[str, tuple[float, bool]] = {}
        """Wall time (s) and whether it was reused, of every piece run or reused so far."""

    def run(self, name: str, settings: Settings, outputs: Sequence[Path],
            make: Callable[[], Result], label: str | None = None) -> Result:
        """The result of piece ``name``; reruns it if its settings or outputs changed.

        ``label`` names the piece in `walls` (default: ``name``).
        """
        if self.finished(name, settings, outputs, label):
            return self.done[name].result
        start = time.perf_counter()
        result = make()
        self.record(name, settings, result, time.perf_counter() - start, outputs, label)
        return result

    def result(self, name: str) -> Result:
        """The stored result of the finished piece ``name``."""
        return self.done[name].result

    def finished(self, name: str, settings: Settings, outputs: Sequence[Path],
                 label: str | None = None) -> bool:
        """Whether piece ``name`` is done with these settings and made exactly these outputs
        (then it counts as reused in `walls`); says on stderr why a done piece is redone."""
        entry = self.done.get(name)
        if entry is None or entry.settings != settings:
            return False
        problem = self._changed_output(entry, outputs)
        if problem:
            print(f"{self.path}: redoing piece {name!r}: {problem}", file=sys.stderr)
            return False
        self.walls[label or name] = (entry.wall_s, True)
        return True

    def record(self, name: str, settings: Settings, result: Result, wall_s: float,
               outputs: Sequence[Path], label: str | None = None) -> None:
        """Record piece ``name`` as finished with the digests of its ``outputs`` (pieces made
        elsewhere, e.g. by worker jobs, too)."""
        self.done[name] = Piece(settings, wall_s, result,
                                {self._key(p): file_sha256(p) for p in outputs})
        atomic_write_text(self.path, json.dumps(
            {piece: entry.to_json() for piece, entry in self.done.items()}, indent=2,
            sort_keys=True))
        self.walls[label or name] = (wall_s, False)

    def _key(self, output: Path) -> str:
        """An output's name in the record: its path relative to the record's folder."""
        return Path(os.path.relpath(output, self.path.parent)).as_posix()

    def _changed_output(self, entry: Piece, outputs: Sequence[Path]) -> str | None:
        """Why the outputs are not those the piece made, or None when they are."""
        made = entry.outputs
        if made is None:
            return "it was recorded without the digests of its outputs"
        for output in outputs:
            key = self._key(output)
            if key not in made:
                return f"{output} is not among the outputs it recorded"
            try:
                digest = file_sha256(output)
            except FileNotFoundError:
                return f"its output {output} is missing"
            except (ValueError, OSError) as err:
                return f"its output {output} does not read ({err})"
            if digest != made[key]:
                return f"its output {output} was changed or replaced since it was made"
        return None


def policy_fingerprint(policies: Path) -> dict[str, str]:
    """What identifies the policies a piece used: the digest of each policy directory's files
    (weights, manifest, sub-agents), so swapped or retrained policies are evaluated anew."""
    return {manifest.parent.name: tree_sha256(manifest.parent)
            for manifest in sorted(Path(policies).glob("*/manifest.json"))}


def _load(path: Path) -> dict[str, Piece]:
    """The record in ``path``, checked field by field: a ValueError names the file, the piece
    and the field that is not of the shape `Pieces.record` writes."""
    done = read_json(path)
    if not isinstance(done, dict):
        raise ValueError(f"{path}: expected a JSON object of finished pieces by name, got "
                         f"{type(done).__name__}; remove it to redo every piece")
    for name, entry in done.items():
        where = f"{path}: piece {name!r}"
        json_field(where, entry, "settings", lambda v: isinstance(v, dict), "a JSON object")
        json_field(where, entry, "wall_s", lambda v: is_number(v) and v >= 0,
                   "a number of seconds >= 0")
        if "outputs" in entry:
            json_field(where, entry, "outputs", lambda v: isinstance(v, dict) and all(
                isinstance(d, str) for d in v.values()), "a JSON object of digests by file")
    return {name: Piece.from_json(entry) for name, entry in done.items()}
