"""The records of a sweep, and their JSON (``points/<point>.json``, ``results.json``).

- `SweepPoint`: one point, its values, the spec it was computed under, and its `Outcome`;
- `Outcome`: a point's status with its result (`Robustness` or `Maneuvering`) or its error;
- `Robustness` and `MethodAtPoint`: each method's evaluation at a point, with intervals of
  its means and its wall time;
- `Maneuvering`: the vessel's calm-water `ManeuveringFigures` and its `StraightRun` in the
  point's wind.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from usv_mujoco.experiments.runs.pieces import Settings
from usv_mujoco.experiments.runs.records import RATE_METRICS, Metrics
from usv_mujoco.experiments.statistics import Interval, interval_from_json, interval_json
from usv_mujoco.vessel.maneuvering import ManeuveringFigures, StraightRun

MEAN_METRICS = ("path_length_m", "time_to_goal_s", "min_clearance_m")
"""Evaluation metrics that are means over episodes; they get a normal 95% interval."""
STATUSES = ("ok", "failed")
"""A point's status: computed, or failed with an error."""


@dataclasses.dataclass(frozen=True)
class MethodAtPoint:
    """One method evaluated at a point: its metrics, a normal 95% interval of each mean, and
    the evaluation's wall time."""

    metrics: Metrics
    path_length_m_ci: Interval | None
    time_to_goal_s_ci: Interval | None
    min_clearance_m_ci: Interval | None
    wall_time_s: float

    def value(self, name: str) -> float | None:
        """Metric ``name`` (a rate or a mean)."""
        return getattr(self.metrics, name)

    def interval(self, name: str) -> Interval | None:
        """The 95% interval of metric ``name`` (a rate's Wilson, a mean's normal)."""
        return getattr(self.metrics if name in RATE_METRICS else self, f"{name}_ci")

    def to_json(self) -> dict[str, object]:
        """The method's figures as JSON data: its metrics, flat beside the intervals."""
        return {**self.metrics.to_json(),
                **{f"{name}_ci": interval_json(self.interval(name)) for name in MEAN_METRICS},
                "wall_time_s": self.wall_time_s}

    @classmethod
    def from_json(cls, data: Mapping) -> MethodAtPoint:
        """The figures `to_json` wrote."""
        return cls(Metrics.from_json(data),
                   *(interval_from_json(data[f"{name}_ci"]) for name in MEAN_METRICS),
                   wall_time_s=data["wall_time_s"])


@dataclasses.dataclass(frozen=True)
class Robustness:
    """A robustness point's result: each method's evaluation; where the sweep retrains, the
    retraining's wall time and the policies it made."""

    methods: dict[str, MethodAtPoint]
    retrain_wall_time_s: float | None = None
    policies_dir: str | None = None

    def to_json(self) -> dict[str, object]:
        """The result as JSON data (the retraining's fields only where it retrained)."""
        data: dict[str, object] = {"methods": {m: r.to_json() for m, r in self.methods.items()}}
        if self.retrain_wall_time_s is not None:
            data.update(retrain_wall_time_s=self.retrain_wall_time_s,
                        policies_dir=self.policies_dir)
        return data

    @classmethod
    def from_json(cls, data: Mapping) -> Robustness:
        """The result `to_json` wrote."""
        return cls({m: MethodAtPoint.from_json(r) for m, r in data["methods"].items()},
                   data.get("retrain_wall_time_s"), data.get("policies_dir"))


@dataclasses.dataclass(frozen=True)
class Maneuvering:
    """A maneuvering point's result: the vessel's calm-water trials, and its course-keeping
    straight run in the point's wind (in calm air where the sweep has no wind axis)."""

    figures: ManeuveringFigures
    straight_run: StraightRun

    def to_json(self) -> dict[str, object]:
        """The result as JSON data: the two records' fields, each under its name."""
        return {"figures": dataclasses.asdict(self.figures),
                "straight_run": dataclasses.asdict(self.straight_run)}

    @classmethod
    def from_json(cls, data: Mapping) -> Maneuvering:
        """The result `to_json` wrote."""
        return cls(*(kind(**{f.name: data[name][f.name] for f in dataclasses.fields(kind)})
                     for name, kind in (("figures", ManeuveringFigures),
                                        ("straight_run", StraightRun))))


Result = Robustness | Maneuvering
"""What a point computes, by study."""


@dataclasses.dataclass(frozen=True)
class Outcome:
    """How computing a point went: its result, or its error."""

    status: str
    """One of `STATUSES`."""
    wall_time_s: float | None
    """Its wall time (None: its worker died)."""
    result: Result | None = None
    """With ``ok``: the result."""
    error: str | None = None
    """With ``failed``: the exception, on one line."""
    traceback: str | None = None
    """With ``failed``: its traceback, where the worker lived to give it."""

    @property
    def ok(self) -> bool:
        """Whether the point was computed."""
        return self.status == "ok"

    def to_json(self) -> dict[str, object]:
        """The outcome as JSON data: only the fields its status has."""
        data: dict[str, object] = {"status": self.status, "wall_time_s": self.wall_time_s}
        if self.result is not None:
            data["result"] = self.result.to_json()
        data.update({k: v for k, v in (("error", self.error), ("traceback", self.traceback))
                     if v is not None})
        return data

    @classmethod
    def from_json(cls, data: Mapping, study: str) -> Outcome:
        """The outcome `to_json` wrote, of a point of ``study``."""
        result = data.get("result")
        if result is not None:
            result = (Robustness if study == "robustness" else Maneuvering).from_json(result)
        return cls(data["status"], data["wall_time_s"], result, data.get("error"),
                   data.get("traceback"))


@dataclasses.dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep as ``points/<point>.json`` holds it."""

    name: str
    """The point's file-name stem (`axes.Point.name`)."""
    values: tuple[tuple[str, float], ...]
    """(path, absolute value) of every axis, in axis order."""
    spec: Settings
    """What its result depends on (`SweepSpec.point_spec`, with the policies' digests), as
    JSON data: compared with the asked sweep's on resume."""
    outcome: Outcome

    def to_json(self) -> dict[str, object]:
        """The point as JSON data: its outcome's fields flat beside its name, values, spec."""
        return {"name": self.name, "values": dict(self.values), "spec": self.spec,
                **self.outcome.to_json()}

    @classmethod
    def from_json(cls, data: Mapping) -> SweepPoint:
        """The point `to_json` wrote."""
        return cls(data["name"], tuple(data["values"].items()), data["spec"],
                   Outcome.from_json(data, data["spec"]["study"]))
