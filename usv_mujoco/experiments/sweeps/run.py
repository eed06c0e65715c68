"""Running a sweep: the points not yet stored, on a backend, then the CSV, JSON and plot.

Finished points are stored one JSON per point in ``DIR/points/`` as they complete, each a piece
of ``DIR/pieces.json`` (`pieces.Pieces`: its spec and the digest of its file); a rerun skips
points done with the same spec whose file is unchanged, redoes a missing or changed one, and
refuses to mix in points of a different sweep. A failing point is stored with its error and
reported at the end (and computed again by a rerun); the other points go on. A directory of
points stored before sweeps kept pieces resumes too: its computed points are recorded as
pieces on the first rerun.
``DIR/results.csv`` (tidy), ``results.json`` and ``results.png`` cover the sweep's points.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.runs.backends import BACKENDS, check_workers, run_on
from usv_mujoco.experiments.runs.pieces import Pieces, Settings
from usv_mujoco.experiments.runs.records import read_record
from usv_mujoco.experiments.sweeps.axes import Point
from usv_mujoco.experiments.sweeps.jobs import PointJob, policy_digests, run_point
from usv_mujoco.experiments.sweeps.plots import plot_png
from usv_mujoco.experiments.sweeps.records import STATUSES, Outcome, SweepPoint
from usv_mujoco.experiments.sweeps.spec import SweepSpec
from usv_mujoco.experiments.sweeps.tables import csv_text, result_rows
from usv_mujoco.io import (
    atomic_write_bytes,
    atomic_write_text,
    dumps,
    json_field,
    locked_directory,
    make_dir,
    read_json,
)

PIECES_FILE = "pieces.json"
"""The sweep's record of finished points (`pieces.Pieces`), in its output directory."""


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """What a sweep produced."""

    spec: SweepSpec
    """The sweep."""
    records: tuple[SweepPoint, ...]
    """Point records in point order (stored ones and new ones)."""
    computed: tuple[str, ...]
    """Names of the points computed by this run (the others were stored)."""
    csv_path: Path
    """The tidy CSV."""
    json_path: Path
    """The JSON of the spec and every point."""
    plot_path: Path | None
    """The plot (None when no point succeeded)."""

    @property
    def failed(self) -> tuple[SweepPoint, ...]:
        """Records of the failing points."""
        return tuple(r for r in self.records if not r.outcome.ok)


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = False,
) -> SweepResult:
    """Run the points of ``spec`` not yet stored in ``out_dir``; write CSV, JSON and plot.

    Output: ``points/<point>.json`` (one per point, as it completes), ``results.csv``,
    ``results.json`` and ``results.png``. Raises ValueError when ``out_dir`` holds a point of
    a different sweep under the same name. The sweep holds the lock of ``out_dir``
    (`locked_directory`): a second sweep into the same directory fails at once.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {list(BACKENDS)}")
    workers = check_workers(workers)
    if spec.policies_dir is not None:
        spec = dataclasses.replace(spec, policies_dir=str(Path(spec.policies_dir).resolve()))
    if spec.study == "robustness" and not spec.retrain:
        for method in spec.methods:  # fail once, here, on missing or mismatched policies
            registry.load_policy(method, spec.policies_dir, seed=spec.seed, vessel=spec.base)
    with locked_directory(Path(out_dir).resolve(), subdirs=("points",)) as locked:
        return _run_points(spec, locked, backend, workers, ray_address, progress)


def _run_points(spec: SweepSpec, out_dir: Path, backend: str, workers: int,
                ray_address: str | None, progress: bool) -> SweepResult:
    points_dir = make_dir(out_dir / "points")
    pieces = Pieces(out_dir / PIECES_FILE)
    digests = policy_digests(spec)
    expected = {}
    for point in spec.points():
        expected[point.name] = spec.point_spec(point)
        if digests:
            expected[point.name]["policy_sha256"] = digests
    records: dict[str, SweepPoint] = {}
    jobs = []
    for point in spec.points():
        stored = _resume(pieces, points_dir / f"{point.name}.json", point, expected[point.name])
        if stored is not None:
            records[point.name] = stored
        else:
            jobs.append(PointJob(spec, point, str(points_dir / point.name)))

    from tqdm.auto import tqdm

    bar = tqdm(total=len(jobs), disable=not progress, unit="point", desc=f"sweep {spec.study}")

    def on_done(job: PointJob, outcome: Outcome) -> None:
        name, path = job.point.name, points_dir / f"{job.point.name}.json"
        text = dumps(SweepPoint(name, job.point.values, expected[name], outcome).to_json())
        atomic_write_text(path, text)
        records[name] = SweepPoint.from_json(json.loads(text))  # as a rerun reads it back
        if outcome.ok:
            pieces.record(_piece(job.point), expected[name], None, outcome.wall_time_s, [path],
                          job.point.label)
        bar.update(1)

    try:
        for (job,), outcome in run_on(backend, run_point, [(job,) for job in jobs], workers,
                                      ray_address):
            if isinstance(outcome, BaseException):  # the worker died: report, keep the others
                outcome = Outcome("failed", None, error=f"{type(outcome).__name__}: {outcome}")
            on_done(job, outcome)
    finally:
        bar.close()
    ordered = tuple(records[p.name] for p in spec.points())
    csv_path, json_path = out_dir / "results.csv", out_dir / "results.json"
    atomic_write_text(csv_path, csv_text(spec, ordered))
    atomic_write_text(json_path, dumps({
        "spec": {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec) if f.init},
        "axes": [dataclasses.asdict(a) for a in spec.resolved_axes],
        "points": [point.to_json() for point in ordered],
    }))
    rows = result_rows(spec, ordered)
    plot_path: Path | None = out_dir / "results.png"
    if rows:
        atomic_write_bytes(plot_path, plot_png(spec, rows))
    else:  # no point succeeded: no plot, and none left from an earlier run
        plot_path.unlink(missing_ok=True)
        plot_path = None
    return SweepResult(spec, ordered, tuple(j.point.name for j in jobs), csv_path, json_path,
                       plot_path)


def _piece(point: Point) -> str:
    """The piece name of a point."""
    return f"point/{point.name}"


def _resume(pieces: Pieces, path: Path, point: Point, expected: Settings) -> SweepPoint | None:
    """The stored point ``path`` if it is done under ``expected`` (`Pieces.finished`), else None:
    compute it. A point another sweep stored raises ValueError; a computed point stored
    without a piece (by a sweep before sweeps kept pieces) is recorded as one and reused."""
    done = pieces.done.get(_piece(point))
    if done is not None:
        _check_same_sweep(path, done.settings, expected)
        if pieces.finished(_piece(point), expected, [path], point.label):
            return _stored_point(path, expected)
        return None
    stored = _stored_point(path, expected)
    if stored is None or not stored.outcome.ok:
        return None
    pieces.record(_piece(point), expected, None, stored.outcome.wall_time_s or 0.0, [path],
                  point.label)
    return stored


def _check_same_sweep(path: Path, stored: Settings, expected: Settings) -> None:
    """ValueError naming every field that differs (as a dotted path, e.g. ``vessel.windage``)
    if a point was stored under another sweep's spec; a field the stored spec lacks is one a
    later version of the sweep records (the vessel's windage, the straight run), so the point
    was computed without it."""
    if stored != expected:
        differences, missing = _differences(stored, expected)
        note = ("; the stored point predates these fields, so it was computed without them"
                if missing else "")
        raise ValueError(f"{path} belongs to a different sweep ({'; '.join(differences)}"
                         f"{note}); use another output directory or remove the file")


def _differences(stored: Settings, expected: Settings,
                 prefix: str = "") -> tuple[list[str], bool]:
    """Each leaf where two specs differ, ``PATH: stored S, asked A``; and whether the stored
    spec lacks a field the asked one has."""
    lines, missing = [], False
    for key in sorted(set(stored) | set(expected)):
        name = f"{prefix}{key}"
        if key not in stored or key not in expected:
            missing |= key not in stored
            lines.append(f"{name}: stored {_shown(stored, key)}, asked {_shown(expected, key)}")
        elif isinstance(stored[key], dict) and isinstance(expected[key], dict):
            more, lacks = _differences(stored[key], expected[key], f"{name}.")
            lines += more
            missing |= lacks
        elif stored[key] != expected[key]:
            lines.append(f"{name}: stored {stored[key]!r}, asked {expected[key]!r}")
    return lines, missing


def _shown(spec: Settings, key: str) -> str:
    return repr(spec[key]) if key in spec else "nothing"


def _stored_point(path: Path, expected: Settings) -> SweepPoint | None:
    """The stored point ``path``, None when absent; ValueError if another sweep wrote it, or
    naming the field that is not of the shape a point record has."""
    if not path.exists():
        return None
    data = read_json(path)
    stored = json_field(path, data, "spec", lambda v: isinstance(v, dict), "a JSON object")
    status = json_field(path, data, "status", lambda v: v in STATUSES, "'ok' or 'failed'")
    if status == "ok":
        json_field(path, data, "result", lambda v: isinstance(v, dict),
                   "a JSON object (the point's result)")
    _check_same_sweep(path, stored, expected)
    return read_record(path, SweepPoint.from_json)


# -- tables ----------------------------------------------------------------------------------------
