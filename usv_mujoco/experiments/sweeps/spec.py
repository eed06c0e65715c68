"""`SweepSpec`: what a sweep computes, validated once; everything a point's result depends on.

Studies:

- ``robustness``: every point evaluates the methods on the same seeded episodes. By default the
  policies were trained on the base vessel and only the physics changes (robustness of the
  policies to model error; the scenes' course autopilot is built from the point's vessel, so
  the low-level control knows the new physics and only the learned policy does not). With
  ``retrain`` the trained policies the methods need are first retrained at the point, into
  ``DIR/points/<point>/`` (on a multi-node Ray cluster DIR must be on a shared file system).
- ``maneuvering``: physics only: top speed, turning circle, crash stop and a 10/10 zig-zag
  per point on calm water (`maneuvering_figures`), and a course-keeping straight run north at
  top speed in the point's wind, its drift angle and speed loss (`straight_run`, its gusts
  drawn from the sweep's seed; in calm air where no wind axis is swept). It takes no current
  axis: in a uniform current the motion through the water is the same, and trials are
  measured through the water (IMO corrects them for current); and no wave axis: its trials
  are on calm water.
"""

from __future__ import annotations

import dataclasses
import json
import math

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.runs.evaluation import check_task
from usv_mujoco.experiments.runs.pieces import Settings
from usv_mujoco.experiments.runs.rollout import check_seed
from usv_mujoco.experiments.sweeps.axes import (
    CURRENT,
    WAVE_AXES,
    WEATHER_AXES,
    WIND_AXES,
    Axis,
    Point,
    axis_error,
    expand,
)
from usv_mujoco.suite.task_table import task_entry
from usv_mujoco.vessel.maneuvering import STRAIGHT_RUN_COURSE, STRAIGHT_RUN_S
from usv_mujoco.vessel.params import VesselParams

STUDIES = ("robustness", "maneuvering")
"""Kinds of sweep: evaluate methods per point, or measure maneuvering figures per point."""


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
    """Evaluation seed: every point meets the same scenes (and retrains with this seed); in
    the maneuvering study, the seed of the straight run's gusts."""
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
        check_seed(self.seed)
        if not self.axes:
            raise axis_error("give at least one axis")
        base = self.base
        axes = tuple(Axis.parse(text, base) for text in self.axes)
        paths = [a.path for a in axes]
        repeated = sorted({p for p in paths if paths.count(p) > 1})
        if repeated:
            raise axis_error(f"axis paths given more than once: {repeated}")
        object.__setattr__(self, "resolved_axes", axes)
        if self.study == "maneuvering":
            if CURRENT in paths:
                raise ValueError(
                    "the maneuvering study takes no current axis: in a uniform current the "
                    "motion through the water is the same, and trials are measured through it"
                )
            waves = sorted(set(paths) & set(WAVE_AXES))
            if waves:
                raise ValueError(f"the maneuvering study takes no wave axis ({waves}): its "
                                 f"trials are on calm water; valid weather axes there: "
                                 f"{list(WIND_AXES)}")
            if self.retrain:
                raise ValueError("retrain applies to the robustness study only")
            return
        registry.check_methods(self.methods)
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        check_task(self.task)
        if CURRENT in paths and self.task == "path_planning_current":
            raise ValueError("a current axis needs a task without a random current, e.g. "
                             "path_planning (path_planning_current draws its own)")
        weather = sorted(set(paths) & set(WEATHER_AXES))
        own = sorted(task_entry(self.task).defaults.keys() & {"wind", "waves"})
        if weather and own:
            raise ValueError(f"weather axes {weather} need a task without weather of its own, "
                             f"e.g. path_planning ({self.task} has its own {own})")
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

    def point_spec(self, point: Point) -> Settings:
        """What a point's result depends on, as JSON data (stored and compared on resume)."""
        spec: Settings = {
            "study": self.study,
            "preset": self.preset,
            "values": dict(point.values),
            "vessel": dataclasses.asdict(point.vessel(self.base)),
        }
        current = point.current()
        if current is not None:
            spec["current_m_s"] = list(current)
        weather = point.weather()
        if weather:
            spec["weather"] = {name: dataclasses.asdict(value) for name, value in weather.items()}
        if self.study == "maneuvering":
            spec["straight_run"] = {"course_deg": math.degrees(STRAIGHT_RUN_COURSE),
                                    "duration_s": STRAIGHT_RUN_S, "seed": self.seed}
        else:
            spec.update(
                methods=list(self.methods), episodes=self.episodes, seed=self.seed,
                task=self.task, retrain=self.retrain, retrain_episodes=self.retrain_episodes,
                policies_dir=self.policies_dir,
            )
        return json.loads(json.dumps(spec))
