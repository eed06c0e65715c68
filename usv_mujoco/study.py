"""Parameter sweeps: robustness of the methods to model error, and maneuvering figures.

A sweep is a list of points made from a base vessel preset and axes, each axis a parameter path
with its values: ``mass=0.5x,1x,2x`` (multipliers of the base value), ``added_mass.sway=0,41``
(absolute values), ``current=0,0.1,0.2`` (current speed, m/s). The points are the full grid of
the axes or, one at a time, each axis varied alone with the others at their base values.

Studies:

- ``robustness``: every point evaluates the methods on the same seeded episodes. By default the
  policies were trained on the base vessel and only the physics changes (robustness of the
  policies to model error; the scenes' course autopilot is built from the point's vessel, so
  the low-level control knows the new physics and only the learned policy does not). With
  ``retrain`` the sub-agents, the ensemble and any single-objective baselines asked for are
  first retrained at the point, into ``DIR/points/<point>/`` (on a multi-node Ray cluster DIR
  must be on a shared file system).
- ``maneuvering``: physics only, with `simulate`: top speed, turning circle, crash stop and a
  10/10 zig-zag per point (see `maneuvering_figures`).

Paths: every scalar of `VesselParams.paths()`, every component of a triple (``added_mass.yaw``)
and ``current``. A whole triple (``added_mass``) is rejected: it is three parameters, and the
tidy CSV holds one absolute value per swept column.

The current flows east (+x, from the west). The scenes' route runs south to north, so this is
a cross-current: it sets the vessel sideways, towards the obstacles' lanes, and the autopilot
has to crab; a current along the route would only change the speed over ground. The maneuvering
study takes no current axis: in a uniform current the motion through the water is the same, and
trials are measured through the water (IMO corrects them for current).

Every point is a deterministic function of its spec, so results do not depend on the backend
or on the number of workers. ``local`` runs points in parallel in a pool of ``workers``
processes, one core per point (its evaluation runs with ``workers=1``); ``ray`` submits one
task per point. Finished points are stored one JSON per point in ``DIR/points/`` as they
complete; a rerun skips stored points whose spec matches and refuses to mix in points of a
different sweep. A failing point is stored with its error and reported at the end; the other
points go on. ``DIR/results.csv`` (tidy), ``results.json`` and ``results.png`` cover the
sweep's points. The plot shows every figure against every axis; the other axes are held at
their base values where the sweep has points there (always, one at a time), and pooled over
their values otherwise.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import multiprocessing
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoint import atomic_write_bytes, atomic_write_text
from usv_mujoco import methods as methods_module
from usv_mujoco import suite
from usv_mujoco.evaluation import RATE_METRICS, default_workers, evaluate, wilson_interval
from usv_mujoco.params import VesselParams
from usv_mujoco.report import dumps
from usv_mujoco.simulate import Trajectory, simulate

STUDIES = ("robustness", "maneuvering")
"""Kinds of sweep: evaluate methods per point, or measure maneuvering figures per point."""
BACKENDS = ("local", "ray")
"""Where points run: a process pool on this machine, or Ray tasks."""
CURRENT = "current"
"""Axis path of the current speed (m/s)."""
CURRENT_DIRECTION = (1.0, 0.0)
"""Unit vector (east, north) of the current: flowing east, across the south-to-north route."""
MEAN_METRICS = ("path_length_m", "time_to_goal_s", "min_clearance_m")
"""Evaluation metrics that are means over episodes; they get a normal 95% interval."""
MANEUVERING_METRICS = (
    "top_speed_m_s", "turning_diameter_m", "stopping_distance_m", "zigzag_overshoot_deg"
)
"""Columns of the maneuvering study, in CSV order."""
_Z95 = 1.959963984540054
_REL_TOL = 1e-9
_MAX_NAME = 120


# -- axes and points -------------------------------------------------------------------------------
def axis_paths() -> tuple[str, ...]:
    """Every path an axis may sweep: VesselParams scalars, triple components, ``current``."""
    return (*(p for p in VesselParams.paths() if p not in _triple_names()), CURRENT)


def _triple_names() -> frozenset[str]:
    return frozenset(p.split(".")[0] for p in VesselParams.paths() if "." in p)


def _axis_error(problem: str) -> ValueError:
    return ValueError(
        f"{problem}; an axis is PATH=V1,V2,... with absolute values or multipliers of the base "
        f"value like 0.5x; valid paths: {list(axis_paths())}"
    )


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter with its absolute values."""

    path: str
    """Parameter path: a `VesselParams` path or ``current``."""
    values: tuple[float, ...]
    """Absolute values swept, in the order given (SI units; current speed in m/s)."""
    base: float
    """Value of the path on the base vessel (0 for the current)."""

    @classmethod
    def parse(cls, text: str, base: VesselParams) -> Axis:
        """An axis from ``PATH=V1,V2,...``; ``Vx`` multiplies the base value."""
        path, sep, listed = text.partition("=")
        path = path.strip()
        if not sep or not path:
            raise _axis_error(f"axis {text!r} has no PATH=")
        if path in _triple_names():
            components = [p for p in VesselParams.paths() if p.startswith(f"{path}.")]
            raise _axis_error(
                f"axis path {path!r} is a whole triple; sweep its components one by one "
                f"({', '.join(components)})"
            )
        if path not in axis_paths():
            raise _axis_error(f"unknown axis path {path!r}")
        base_value = 0.0 if path == CURRENT else float(base.get(path))
        tokens = [t.strip() for t in listed.split(",")]
        if not listed.strip() or any(not t for t in tokens):
            raise _axis_error(f"axis {path} has an empty value in {listed!r}")
        values = tuple(_axis_value(path, token, base_value, base) for token in tokens)
        if len(set(values)) != len(values):
            raise _axis_error(f"axis {path} repeats a value: {listed!r}")
        return cls(path, values, base_value)


def _axis_value(path: str, token: str, base_value: float, base: VesselParams) -> float:
    relative = token.lower().endswith("x")
    try:
        number = float(token[:-1] if relative else token)
    except ValueError:
        raise _axis_error(f"axis {path}: {token!r} is neither a number nor a multiplier") from None
    if not math.isfinite(number) or number < 0:
        raise _axis_error(f"axis {path}: {token!r} must be finite and >= 0")
    if relative and path == CURRENT:
        raise _axis_error(f"axis {path}: give current speeds in m/s, not multipliers ({token!r})")
    if relative and base_value == 0.0:
        raise _axis_error(f"axis {path}: the base value is 0, so {token!r} would be 0; give "
                          "absolute values")
    value = number * base_value if relative else number
    if path != CURRENT:
        try:
            base.replace({path: value})
        except ValueError as err:
            raise _axis_error(f"axis {path}: {token!r} gives an invalid vessel ({err})") from None
    return value


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of a sweep: an absolute value for every swept path."""

    values: tuple[tuple[str, float], ...]
    """(path, absolute value) of every axis, in axis order."""

    @property
    def label(self) -> str:
        """The point's values, e.g. ``mass=5.0 current=0.2``."""
        return " ".join(f"{path}={value!r}" for path, value in self.values)

    @property
    def name(self) -> str:
        """File-name stem, e.g. ``mass=5.0_current=0.2``; long ones are cut and hashed."""
        name = self.label.replace(" ", "_")
        if len(name) <= _MAX_NAME:
            return name
        digest = hashlib.sha256(name.encode()).hexdigest()[:16]
        return f"{name[:_MAX_NAME - 17]}~{digest}"

    def vessel(self, base: VesselParams) -> VesselParams:
        """The base vessel with this point's parameters."""
        return base.replace({p: v for p, v in self.values if p != CURRENT})

    def current(self) -> tuple[float, float] | None:
        """The (east, north) current in m/s, or None when the current is not swept."""
        speeds = [v for p, v in self.values if p == CURRENT]
        if not speeds:
            return None
        return (speeds[0] * CURRENT_DIRECTION[0], speeds[0] * CURRENT_DIRECTION[1])


def expand(axes: Sequence[Axis], one_at_a_time: bool = False) -> list[Point]:
    """The points of a sweep: the full grid, or each axis varied alone around the base."""
    if one_at_a_time:
        combos = []
        for i, axis in enumerate(axes):
            for value in axis.values:
                combos.append(tuple(value if j == i else a.base for j, a in enumerate(axes)))
        combos = list(dict.fromkeys(combos))  # the base point once, though several axes hold it
    else:
        combos = list(itertools.product(*(a.values for a in axes)))
    return [Point(tuple(zip((a.path for a in axes), combo, strict=True))) for combo in combos]


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes; everything a point's result depends on."""

    axes: tuple[str, ...]
    """Axes as written, ``PATH=V1,V2,...``."""
    study: str = "robustness"
    """``robustness`` (evaluate methods) or ``maneuvering`` (physics only)."""
    preset: str = "paper"
    """Base vessel preset (`VesselParams.preset`)."""
    methods: tuple[str, ...] = ("ensemble",)
    """Methods evaluated at every point (robustness)."""
    episodes: int = 200
    """Seeded episodes per method and point (robustness)."""
    seed: int = 0
    """Evaluation seed: every point meets the same scenes (and retrains with this seed)."""
    task: str = "path_planning"
    """Suite task evaluated (robustness)."""
    one_at_a_time: bool = False
    """Vary each axis alone around the base instead of the full grid."""
    retrain: bool = False
    """Retrain the needed policies at every point before evaluating (robustness)."""
    retrain_episodes: int | None = None
    """Training episodes per retrained method; None: each method's paper budget."""
    policies_dir: str | None = None
    """Policies trained on the base vessel (None: the shipped ones); not with ``retrain``."""
    resolved_axes: tuple[Axis, ...] = dataclasses.field(init=False, repr=False, compare=False)
    """The parsed axes, absolute values resolved against the base preset."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "axes", tuple(self.axes))
        object.__setattr__(self, "methods", tuple(self.methods))
        if self.study not in STUDIES:
            raise ValueError(f"unknown study {self.study!r}; valid studies: {list(STUDIES)}")
        if not self.axes:
            raise _axis_error("give at least one axis")
        base = self.base
        axes = tuple(Axis.parse(text, base) for text in self.axes)
        paths = [a.path for a in axes]
        repeated = sorted({p for p in paths if paths.count(p) > 1})
        if repeated:
            raise _axis_error(f"axis paths given more than once: {repeated}")
        object.__setattr__(self, "resolved_axes", axes)
        if self.study == "maneuvering":
            if CURRENT in paths:
                raise ValueError(
                    "the maneuvering study takes no current axis: in a uniform current the "
                    "motion through the water is the same, and trials are measured through it"
                )
            if self.retrain:
                raise ValueError("retrain applies to the robustness study only")
            return
        valid = list(methods_module.EVALUATION_METHODS)
        if not self.methods:
            raise ValueError(f"give at least one method; valid methods: {valid}")
        for method in self.methods:
            if method not in valid:
                raise ValueError(f"unknown method {method!r}; valid methods: {valid}")
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        valid_tasks = [t for _, t in suite.ALL_TASKS]
        if self.task not in valid_tasks:
            raise ValueError(f"unknown task {self.task!r}; valid tasks: {valid_tasks}")
        if CURRENT in paths and self.task == "path_planning_current":
            raise ValueError("a current axis needs a task without a random current, e.g. "
                             "path_planning (path_planning_current draws its own)")
        if self.retrain and self.policies_dir is not None:
            raise ValueError("retrain trains its own policies under DIR/points/<point>/; "
                             "drop --policies")
        if self.retrain_episodes is not None and self.retrain_episodes < 1:
            raise ValueError(f"retrain episodes must be >= 1, got {self.retrain_episodes}")

    @property
    def base(self) -> VesselParams:
        """The base vessel."""
        return VesselParams.preset(self.preset)

    def points(self) -> list[Point]:
        """The sweep's points, in order."""
        return expand(self.resolved_axes, self.one_at_a_time)

    def point_spec(self, point: Point) -> dict[str, Any]:
        """What a point's result depends on, as JSON data (stored and compared on resume)."""
        spec: dict[str, Any] = {
            "study": self.study,
            "preset": self.preset,
            "values": dict(point.values),
            "vessel": dataclasses.asdict(point.vessel(self.base)),
        }
        current = point.current()
        if current is not None:
            spec["current_m_s"] = list(current)
        if self.study == "robustness":
            spec.update(
                methods=list(self.methods), episodes=self.episodes, seed=self.seed,
                task=self.task, retrain=self.retrain, retrain_episodes=self.retrain_episodes,
                policies_dir=self.policies_dir,
            )
        return json.loads(json.dumps(spec))


# -- maneuvering -----------------------------------------------------------------------------------
RUDDER_THRUST_FRACTION = 0.0
"""The thrust-differential "rudder" hard over: one thruster at full forward thrust, the other
at this fraction of it (stopped). Used by the turning circle and the zig-zag. At 0.5 the paper
vessel's 10/10 overshoot is about 37 deg and at 0.25 the turn cannot be checked at all: the hull
is directionally unstable (Munk moment, sway added mass 15x surge's), so only a hard rudder
gives a zig-zag."""
ZIGZAG_SWITCH_DEG = 10.0
"""Heading deviation at which the zig-zag rudder is reversed (deg)."""
STOP_SPEED_M_S = 0.05
"""Crash stop: the vessel counts as stopped below this speed over ground (m/s)."""
MANEUVER_TIMESTEP_S = 0.01
"""Command and sampling step of the maneuvers (s): the MJCF physics step, so the zig-zag
switches within 0.01 s of reaching its heading."""
_FIRST_DURATION_S = 10.0
_MAX_DURATION_S = 640.0


@dataclasses.dataclass(frozen=True)
class ManeuveringFigures:
    """Standard maneuvering figures of one vessel on calm water; None where undefined."""

    top_speed_m_s: float | None
    """Steady surge speed, both thrusters full forward, from rest (m/s); None if never steady."""
    turning_diameter_m: float | None
    """Steady turning circle of the centre, from top speed with the rudder hard over: mean of
    the x and y extents over the last full turn of two (m)."""
    stopping_distance_m: float | None
    """Crash stop: distance over ground from top speed, both thrusters full reverse (thrusters
    start from zero, one lag time constant from full ahead), until speed < 0.05 m/s (m)."""
    zigzag_overshoot_deg: float | None
    """First overshoot of a 10/10 zig-zag from top speed: rudder hard to port, reversed when the
    heading has turned 10 deg, peak heading beyond 10 deg (deg); None if not checked."""


def maneuvering_figures(params: VesselParams) -> ManeuveringFigures:
    """The four maneuvering figures of ``params``, all simulated with `simulate`."""
    full, reverse = params.max_thrust_forward, params.max_thrust_reverse
    rudder = RUDDER_THRUST_FRACTION * full
    top = _simulate_until(params, (full, full), (0.0, 0.0, 0.0), _steady_surge)
    if top is None:
        return ManeuveringFigures(None, None, None, None)
    speed = float(top.u[-1])
    approach = (speed, 0.0, 0.0)

    turn = _simulate_until(params, (rudder, full), approach,
                           lambda tr: tr.psi[-1] - tr.psi[0] >= 4 * math.pi)
    diameter = None
    if turn is not None:
        last = turn.psi >= turn.psi[-1] - 2 * math.pi
        diameter = 0.5 * float(np.ptp(turn.x[last]) + np.ptp(turn.y[last]))

    stop = _simulate_until(params, (-reverse, -reverse), approach,
                           lambda tr: bool(np.any(tr.speed < STOP_SPEED_M_S)))
    distance = None if stop is None else _stopping_distance(stop)
    return ManeuveringFigures(speed, diameter, distance,
                              _zigzag_overshoot(params, approach, (rudder, full), (full, rudder)))


def _simulate_until(
    params: VesselParams,
    thrust: tuple[float, float],
    initial_velocity: tuple[float, float, float],
    done: Callable[[Trajectory], bool],
) -> Trajectory | None:
    """Simulate from 10 s on, doubling the duration until ``done`` (None after 640 s)."""
    duration = _FIRST_DURATION_S
    while duration <= _MAX_DURATION_S:
        trajectory = simulate(params, thrust, duration, control_timestep=MANEUVER_TIMESTEP_S,
                              initial_velocity=initial_velocity)
        if done(trajectory):
            return trajectory
        duration *= 2
    return None


def _stopping_distance(stop: Trajectory) -> float:
    """Distance over ground until the speed first drops below `STOP_SPEED_M_S` (m)."""
    k = int(np.argmax(stop.speed < STOP_SPEED_M_S))
    if k == 0:
        return 0.0
    steps = np.hypot(np.diff(stop.x[: k + 1]), np.diff(stop.y[: k + 1]))
    s0, s1 = stop.speed[k - 1], stop.speed[k]
    fraction = (s0 - STOP_SPEED_M_S) / (s0 - s1)  # the crossing, inside the last step
    return float(steps[:-1].sum() + fraction * steps[-1])


def _steady_surge(trajectory: Trajectory) -> bool:
    """The surge speed changed by less than 1e-4 of itself over the last 10% of the run."""
    tail = trajectory.u[-max(2, len(trajectory.u) // 10):]
    return float(np.ptp(tail)) <= 1e-4 * abs(float(tail[-1]))


def _zigzag_overshoot(
    params: VesselParams,
    approach: tuple[float, float, float],
    to_port: tuple[float, float],
    to_starboard: tuple[float, float],
) -> float | None:
    """First 10/10 zig-zag overshoot (deg): re-simulates with the rudder reversed at the switch."""
    switch = math.radians(ZIGZAG_SWITCH_DEG)
    duration = 4 * _FIRST_DURATION_S
    n = round(duration / MANEUVER_TIMESTEP_S)
    first = simulate(params, to_port, duration, control_timestep=MANEUVER_TIMESTEP_S,
                     initial_velocity=approach)
    reached = np.nonzero(first.psi - first.psi[0] >= switch)[0]
    if len(reached) == 0:
        return None
    k = int(reached[0])  # the rudder is reversed for the command that follows sample k
    commands = np.array([to_port] * k + [to_starboard] * (n - k), dtype=float)
    second = simulate(params, commands, duration, control_timestep=MANEUVER_TIMESTEP_S,
                      initial_velocity=approach)
    deviation = second.psi[k:] - second.psi[0]
    peak = int(np.argmax(deviation))
    if peak == len(deviation) - 1:  # still turning to port at the end: the turn was not checked
        return None
    return math.degrees(float(deviation[peak])) - ZIGZAG_SWITCH_DEG


# -- running one point -----------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class PointJob:
    """Everything a worker needs to compute one point (picklable, paths absolute)."""

    spec: SweepSpec
    """The sweep."""
    point: Point
    """The point."""
    point_dir: str
    """Where the point's retrained policies go."""


def run_point(job: PointJob) -> dict[str, Any]:
    """Compute one point: its status, result or error, and wall time.

    Never raises for a failing point: the error is returned, so the other points go on.
    """
    start = time.perf_counter()
    record: dict[str, Any] = {}
    try:
        if job.spec.study == "maneuvering":
            figures = maneuvering_figures(job.point.vessel(job.spec.base))
            result: dict[str, Any] = dataclasses.asdict(figures)
        else:
            result = _robustness(job)
    except Exception as exc:  # a failing point is reported with its error; the others go on
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                      traceback=traceback.format_exc())
    else:
        record.update(status="ok", result=result)
    record["wall_time_s"] = time.perf_counter() - start
    return record


def _task_kwargs(spec: SweepSpec, point: Point) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"vessel": point.vessel(spec.base)}
    current = point.current()
    if current is not None:
        kwargs["current"] = current
    return kwargs


def _robustness(job: PointJob) -> dict[str, Any]:
    spec, point = job.spec, job.point
    kwargs = _task_kwargs(spec, point)
    result: dict[str, Any] = {"methods": {}}
    policies = spec.policies_dir
    if spec.retrain:
        start = time.perf_counter()
        policies = str(_retrain(spec, kwargs, Path(job.point_dir)))
        result["retrain_wall_time_s"] = time.perf_counter() - start
        result["policies_dir"] = policies
    for method in spec.methods:  # one evaluation per method, to time each
        start = time.perf_counter()
        report, episodes = evaluate([method], episodes=spec.episodes, seed=spec.seed,
                                    task=spec.task, workers=1, policies_dir=policies,
                                    task_kwargs=kwargs)
        summary = report["methods"][method]
        runs = episodes[method]
        reached = [r for r in runs if r.goal_reached]
        summary["path_length_m_ci"] = _mean_interval([r.path_length_m for r in reached])
        summary["time_to_goal_s_ci"] = _mean_interval([r.time_to_goal_s for r in reached])
        summary["min_clearance_m_ci"] = _mean_interval(
            [r.min_clearance_m for r in runs if math.isfinite(r.min_clearance_m)]
        )
        summary["wall_time_s"] = time.perf_counter() - start
        result["methods"][method] = summary
    return result


def _mean_interval(values: Sequence[float]) -> list[float] | None:
    """Normal 95% interval of a mean (None below two values)."""
    if len(values) < 2:
        return None
    x = np.asarray(values, dtype=float)
    half = _Z95 * float(x.std(ddof=1)) / math.sqrt(len(x))
    return [float(x.mean()) - half, float(x.mean()) + half]


def policies_for(methods: Iterable[str]) -> tuple[str, ...]:
    """The trained policies ``methods`` use (and ``--retrain`` trains), in training order."""
    methods = set(methods)
    needed = set()
    if methods & {"ensemble", "linear_voting", "rank_voting"}:
        needed.update(methods_module.SUB_AGENTS)
    needed.update(methods & {"ensemble", "per_ddqn", "dueling_dqn"})
    order = (*methods_module.SUB_AGENTS, "ensemble", "per_ddqn", "dueling_dqn")
    return tuple(m for m in order if m in needed)


def _retrain(spec: SweepSpec, task_kwargs: dict[str, Any], point_dir: Path) -> Path:
    """Train the needed methods at the point from scratch; returns its policies directory."""
    shutil.rmtree(point_dir, ignore_errors=True)  # no best policy left over from a failed try
    policies = point_dir / "policies"
    for method in policies_for(spec.methods):
        run_dir = point_dir / "training" / method
        methods_module.train_method(
            method, run_dir, episodes=spec.retrain_episodes, seed=spec.seed,
            policies_dir=policies, task_kwargs=task_kwargs, progress=False,
            command=f"usv-mujoco sweep --retrain (point {point_dir.name})",
        )
        shutil.copytree(run_dir / "policy", policies / method, dirs_exist_ok=True)
    return policies


def _worker_died(exc: BaseException) -> dict[str, Any]:
    """Outcome of a point whose worker died (the job never returned)."""
    return {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "wall_time_s": None}


def policy_digests(spec: SweepSpec) -> dict[str, str]:
    """SHA-256 of every policy the sweep evaluates without retraining, by method.

    Part of every point's spec, so that points evaluated with other policies are not reused.
    """
    if spec.study != "robustness" or spec.retrain:
        return {}
    root = Path(spec.policies_dir) if spec.policies_dir else methods_module.default_policies_dir()
    digests = {}
    for method in policies_for(spec.methods):
        digest = hashlib.sha256()
        for path in sorted(p for p in (root / method).iterdir() if p.is_file()):
            digest.update(path.name.encode() + b"\0" + path.read_bytes())
        digests[method] = digest.hexdigest()
    return digests


# -- backends --------------------------------------------------------------------------------------
OnDone = Callable[[PointJob, dict[str, Any]], None]


def _run_local(jobs: Sequence[PointJob], workers: int, on_done: OnDone) -> None:
    """Points in a pool of ``workers`` processes (in this process when 1), one core each."""
    if workers == 1 or len(jobs) == 1:
        for job in jobs:
            on_done(job, run_point(job))
        return
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(min(workers, len(jobs)),
                                                mp_context=context) as pool:
        futures = {pool.submit(run_point, job): job for job in jobs}
        for future in concurrent.futures.as_completed(futures):
            job = futures[future]
            try:
                record = future.result()
            except Exception as exc:  # the worker died: report the point, keep the others
                record = _worker_died(exc)
            on_done(job, record)


def _run_ray(jobs: Sequence[PointJob], workers: int, address: str | None,
             on_done: OnDone) -> None:
    """One Ray task per point, on the cluster at ``address`` or a local Ray of ``workers`` CPUs.

    A Ray already initialised by the caller is used as it is and left running.
    """
    try:
        import ray
    except ImportError:
        raise ValueError(
            "the ray backend needs Ray: pip install 'usv-mujoco[ray]' (or pip install ray)"
        ) from None
    owned = not ray.is_initialized()
    if owned:
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_point)
        refs = {task.remote(job): job for job in jobs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    record = ray.get(ref)
                except Exception as exc:  # the task's worker died: report, keep the others
                    record = _worker_died(exc)
                on_done(refs[ref], record)
    finally:
        if owned:
            ray.shutdown()


# -- the sweep -------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SweepResult:
    """What a sweep produced."""

    spec: SweepSpec
    """The sweep."""
    records: tuple[dict[str, Any], ...]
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
    def failed(self) -> tuple[dict[str, Any], ...]:
        """Records of the failing points."""
        return tuple(r for r in self.records if r["status"] != "ok")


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
    a different sweep under the same name.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {list(BACKENDS)}")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if spec.policies_dir is not None:
        spec = dataclasses.replace(spec, policies_dir=str(Path(spec.policies_dir).resolve()))
    if spec.study == "robustness" and not spec.retrain:
        for method in spec.methods:  # fail once, here, on missing or mismatched policies
            methods_module.load_method(method, spec.policies_dir, seed=spec.seed)
    out_dir = Path(out_dir).resolve()
    points_dir = out_dir / "points"
    points_dir.mkdir(parents=True, exist_ok=True)

    digests = policy_digests(spec)
    expected = {}
    for point in spec.points():
        expected[point.name] = spec.point_spec(point)
        if digests:
            expected[point.name]["policy_sha256"] = digests
    records: dict[str, dict[str, Any]] = {}
    jobs = []
    for point in spec.points():
        stored = _stored_record(points_dir / f"{point.name}.json", expected[point.name])
        if stored is not None and stored["status"] == "ok":
            records[point.name] = stored
        else:
            jobs.append(PointJob(spec, point, str(points_dir / point.name)))

    from tqdm.auto import tqdm

    bar = tqdm(total=len(jobs), disable=not progress, unit="point", desc=f"sweep {spec.study}")

    def on_done(job: PointJob, outcome: dict[str, Any]) -> None:
        name = job.point.name
        record = {"name": name, "values": dict(job.point.values), "spec": expected[name],
                  **outcome}
        atomic_write_text(points_dir / f"{name}.json", dumps(record))
        records[name] = json.loads(dumps(record))  # as a rerun reads it back
        bar.update(1)

    try:
        if jobs and backend == "ray":
            _run_ray(jobs, workers, ray_address, on_done)
        elif jobs:
            _run_local(jobs, workers, on_done)
    finally:
        bar.close()
    ordered = tuple(records[p.name] for p in spec.points())
    csv_path, json_path = out_dir / "results.csv", out_dir / "results.json"
    atomic_write_text(csv_path, _csv_text(spec, ordered))
    atomic_write_text(json_path, dumps({
        "spec": {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec) if f.init},
        "axes": [dataclasses.asdict(a) for a in spec.resolved_axes],
        "points": list(ordered),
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


def _stored_record(path: Path, expected: dict[str, Any]) -> dict[str, Any] | None:
    """The stored record of a point, None when absent; ValueError if another sweep wrote it."""
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
        stored = record["spec"]
    except (ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{path} is not a point record ({err}); remove it to recompute") from None
    if stored != expected:
        keys = sorted(k for k in set(stored) | set(expected) if stored.get(k) != expected.get(k))
        differences = "; ".join(
            f"{k}: stored {stored.get(k)!r}, asked {expected.get(k)!r}" for k in keys
        )
        raise ValueError(f"{path} belongs to a different sweep ({differences}); use another "
                         "output directory or remove the file")
    return record


# -- tables ----------------------------------------------------------------------------------------
def result_rows(spec: SweepSpec, records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Tidy rows of the successful points: one per point (maneuvering) or point x method.

    Swept paths hold absolute values; every rate and mean has ``_ci_low`` and ``_ci_high``.
    """
    rows = []
    for record in records:
        if record["status"] != "ok":
            continue
        values = dict(record["values"])
        result = record["result"]
        if spec.study == "maneuvering":
            rows.append({**values, **{m: result[m] for m in MANEUVERING_METRICS},
                         "wall_time_s": record["wall_time_s"]})
            continue
        for method in spec.methods:
            m = result["methods"][method]
            row: dict[str, Any] = {**values, "method": method, "episodes": m["episodes"]}
            for name in RATE_METRICS + MEAN_METRICS:
                row[name] = m[name]
                low_high = m[f"{name}_ci"] or (None, None)
                row[f"{name}_ci_low"], row[f"{name}_ci_high"] = low_high
                if name == "path_length_m":
                    row["path_length_m_std"] = m["path_length_m_std"]
            row["min_clearance_m_min"] = m["min_clearance_m_min"]
            row["wall_time_s"] = m["wall_time_s"]
            if spec.retrain:
                row["retrain_wall_time_s"] = result["retrain_wall_time_s"]
            rows.append(row)
    return rows


def _csv_text(spec: SweepSpec, records: Sequence[dict[str, Any]]) -> str:
    rows = result_rows(spec, records)
    paths = [a.path for a in spec.resolved_axes]
    if spec.study == "maneuvering":
        columns = [*paths, *MANEUVERING_METRICS, "wall_time_s"]
    else:
        columns = [*paths, "method", "episodes"]
        for name in RATE_METRICS + MEAN_METRICS:
            columns += [name, f"{name}_ci_low", f"{name}_ci_high"]
            if name == "path_length_m":
                columns.append("path_length_m_std")
        columns += ["min_clearance_m_min", "wall_time_s"]
        if spec.retrain:
            columns.append("retrain_wall_time_s")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row[c] is None else repr(row[c]) if isinstance(row[c], float)
                         else row[c] for c in columns])
    return buffer.getvalue()


def format_table(result: SweepResult) -> str:
    """A plain-text table of the sweep, one line per point (and method)."""
    spec = result.spec
    paths = [a.path for a in spec.resolved_axes]
    width = max(12, *(len(p) for p in paths))
    head = "".join(f"{p:>{width}s} " for p in paths)
    rows = result_rows(spec, result.records)
    if spec.study == "maneuvering":
        lines = [head + "top speed m/s  turning diam m  stop dist m  zig-zag overshoot deg"]
        for row in rows:
            cells = [_cell(row[m], 14) for m in MANEUVERING_METRICS]
            lines.append("".join(f"{row[p]:>{width}.4g} " for p in paths) + " ".join(cells))
        return "\n".join(lines)
    lines = [head + f"{'method':14s} {'success % [95% CI]':>20s} {'goal %':>7s} "
             f"{'no coll. %':>10s} {'path m':>7s} {'wall s':>7s}"]
    for row in rows:
        success = (f"{100 * row['success_rate']:5.1f} [{100 * row['success_rate_ci_low']:4.1f},"
                   f"{100 * row['success_rate_ci_high']:5.1f}]")
        lines.append(
            "".join(f"{row[p]:>{width}.4g} " for p in paths)
            + f"{row['method']:14s} {success:>20s} {100 * row['goal_rate']:7.1f} "
            f"{100 * row['avoidance_rate']:10.1f} {_cell(row['path_length_m'], 7)} "
            f"{row['wall_time_s']:7.1f}"
        )
    return "\n".join(lines)


def _cell(value: float | None, width: int) -> str:
    return f"{'-':>{width}s}" if value is None else f"{value:{width}.3f}"


# -- plots -----------------------------------------------------------------------------------------
def axis_slice(
    rows: Sequence[dict[str, Any]], axes: Sequence[Axis], axis: Axis
) -> tuple[list[dict[str, Any]], list[str]]:
    """Rows to plot against ``axis``, and the other paths averaged over.

    Another axis is held at its base value where some point has it there (always so one at a
    time); otherwise the rows are averaged (pooled) over its values.
    """
    kept, averaged = list(rows), []
    for other in axes:
        if other.path == axis.path:
            continue
        at_base = [r for r in kept if math.isclose(r[other.path], other.base, rel_tol=_REL_TOL)]
        if any(math.isclose(r[other.path], other.base, rel_tol=_REL_TOL) for r in rows):
            kept = at_base
        else:
            averaged.append(other.path)
    return kept, averaged


def _pooled_rate(rows: Sequence[dict[str, Any]], name: str) -> tuple[float, float, float]:
    """Pooled rate and Wilson interval of rows (same episodes, summed counts)."""
    n = sum(int(r["episodes"]) for r in rows)
    k = sum(round(r[name] * r["episodes"]) for r in rows)
    low, high = wilson_interval(k, n)
    return k / n, low, high


def _pooled_path_length(rows: Sequence[dict[str, Any]]) -> tuple[float, float, float] | None:
    """Mean path length over goal-reaching episodes of rows, with a normal 95% interval."""
    groups = [(round(r["goal_rate"] * r["episodes"]), r["path_length_m"],
               r["path_length_m_std"] or 0.0) for r in rows if r["path_length_m"] is not None]
    total = sum(n for n, _, _ in groups)
    if total == 0:
        return None
    mean = sum(n * m for n, m, _ in groups) / total
    if total < 2:
        return mean, math.nan, math.nan
    squares = sum((n - 1) * s * s + n * (m - mean) ** 2 for n, m, s in groups)
    half = _Z95 * math.sqrt(squares / (total - 1) / total)
    return mean, mean - half, mean + half


def _axis_label(axis: Axis) -> str:
    if axis.path == CURRENT:
        return "current speed (m/s, flowing east, across the route)"
    return f"{axis.path} (base {axis.base:.4g})"


def plot_png(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> bytes:
    """PNG of every figure vs every axis: success rate and path length per method (Wilson /
    normal 95% bands) for robustness, the four figures for maneuvering."""
    from matplotlib.figure import Figure

    if spec.study == "maneuvering":
        panels = [("top_speed_m_s", "top speed (m/s)"),
                  ("turning_diameter_m", "turning diameter (m)"),
                  ("stopping_distance_m", "stopping distance (m)"),
                  ("zigzag_overshoot_deg", "10/10 zig-zag overshoot (deg)")]
    else:
        panels = [("success_rate", "success rate"), ("path_length_m", "path length (m)")]
    axes = spec.resolved_axes
    fig = Figure(figsize=(4.2 * len(panels), 3.2 * len(axes)), layout="constrained")
    grid = fig.subplots(len(axes), len(panels), squeeze=False)
    for i, axis in enumerate(axes):
        kept, averaged = axis_slice(rows, axes, axis)
        fixed = [a.path for a in axes if a.path != axis.path and a.path not in averaged]
        note = "; ".join(filter(None, [
            f"{', '.join(fixed)} at base" if fixed else "",
            f"averaged over {', '.join(averaged)}" if averaged else "",
        ]))
        for j, (metric, label) in enumerate(panels):
            ax = grid[i][j]
            lines = spec.methods if spec.study == "robustness" else ("",)
            for method in lines:
                xs, ys, lows, highs = [], [], [], []
                for x in sorted({r[axis.path] for r in kept}):
                    group = [r for r in kept if r[axis.path] == x
                             and (not method or r["method"] == method)]
                    if method and metric == "success_rate":
                        value = _pooled_rate(group, metric)
                    elif method:
                        value = _pooled_path_length(group)
                    else:
                        finite = [r[metric] for r in group if r[metric] is not None]
                        value = (float(np.mean(finite)), math.nan, math.nan) if finite else None
                    if value is not None:
                        xs.append(x)
                        ys.append(value[0])
                        lows.append(value[1])
                        highs.append(value[2])
                ax.plot(xs, ys, marker="o", label=method or None)
                if method:
                    ax.fill_between(xs, lows, highs, alpha=0.2)
            ax.axvline(axis.base, color="grey", linestyle=":", linewidth=1)
            ax.set_xlabel(_axis_label(axis))
            ax.set_ylabel(label)
            if note:
                ax.set_title(note, fontsize=8)
            if metric == "success_rate":
                ax.set_ylim(-0.02, 1.02)
                ax.legend(fontsize=8)
    title = f"{spec.study} sweep of the {spec.preset} vessel"
    if spec.study == "robustness":
        title += f" ({spec.episodes} episodes per point, seed {spec.seed}"
        title += ", retrained per point)" if spec.retrain else ", policies of the base vessel)"
    fig.suptitle(title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


# -- command line ----------------------------------------------------------------------------------
def _comma_list(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError("give at least one name")
    return names


def add_sweep_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``usv-mujoco sweep`` options to ``parser``; sets ``run=run_sweep_command``."""
    parser.add_argument("--study", choices=STUDIES, default="robustness",
                        help="evaluate methods per point, or physics-only maneuvering figures")
    parser.add_argument("--preset", choices=VesselParams.presets(), default="paper",
                        help="base vessel")
    parser.add_argument("--axis", action="append", required=True, metavar="PATH=V1,V2,...",
                        help="swept parameter, repeatable: absolute values or multipliers of "
                             "the base (mass=0.5x,1x,2x, added_mass.sway=0,41, current=0,0.2 "
                             "m/s flowing east)")
    parser.add_argument("--methods", type=_comma_list, default=None,
                        help="comma-separated methods (robustness; default: ensemble)")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per method and point")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--task", default="path_planning", help="suite task (robustness)")
    parser.add_argument("--out", required=True, help="sweep directory (points/, results.*)")
    parser.add_argument("--backend", choices=BACKENDS, default="local")
    parser.add_argument("--ray-address", default=None,
                        help="Ray cluster to join (default: start a local Ray)")
    parser.add_argument("--workers", type=int, default=None,
                        help="points run at once (default: all cores)")
    parser.add_argument("--one-at-a-time", action="store_true",
                        help="vary each axis alone around the base instead of the full grid")
    parser.add_argument("--retrain", action="store_true",
                        help="retrain the needed policies at every point first")
    parser.add_argument("--retrain-episodes", type=int, default=None,
                        help="training episodes per retrained method (default: paper budget)")
    parser.add_argument("--policies", default=None,
                        help="policies trained on the base vessel (default: shipped)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run_sweep_command)
    return parser


def run_sweep_command(args: argparse.Namespace) -> int:
    """Run ``usv-mujoco sweep``: 0 when every point succeeded, 1 when some failed.

    Bad input raises ValueError (the CLI prints it on one line and exits 2).
    """
    if args.study == "maneuvering" and args.methods is not None:
        raise ValueError("the maneuvering study evaluates no methods; drop --methods")
    spec = SweepSpec(
        axes=tuple(args.axis), study=args.study, preset=args.preset,
        methods=tuple(args.methods or ("ensemble",)), episodes=args.episodes, seed=args.seed,
        task=args.task, one_at_a_time=args.one_at_a_time, retrain=args.retrain,
        retrain_episodes=args.retrain_episodes, policies_dir=args.policies,
    )
    result = run_sweep(spec, args.out, backend=args.backend, workers=args.workers,
                       ray_address=args.ray_address, progress=not args.quiet)
    print(format_table(result))
    print(f"{len(result.computed)} point(s) computed, "
          f"{len(result.records) - len(result.computed)} stored; results in {result.csv_path}, "
          f"{result.json_path}" + (f", {result.plot_path}" if result.plot_path else ""))
    for point, record in zip(spec.points(), result.records, strict=True):
        if record["status"] != "ok":
            print(f"usv-mujoco sweep: point {point.label} failed: {record['error']}",
                  file=sys.stderr)
    return 1 if result.failed else 0
