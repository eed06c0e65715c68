"""The results of runs as frozen records, and their JSON: one `to_json` / `from_json` pair each.

Inside the package results travel as these records; they become JSON data only where a file
is written or read (`read_record`, `write_record`), in the schema the shipped files hold:

- `Scenes`: the evaluation scenes of a task;
- `EpisodeResult`: one episode of one method (``episodes_<task>.json``);
- `Metrics` and `Evaluation`: a method's summary over its episodes, and an evaluation of
  several (``usv-mujoco evaluate --json``, ``evaluation_<task>.json``);
- `Comparison`: one method against a reference over training seeds (``seeds.json``);
- `TrainedSeed`, `TrainJob`: what a training job reports per seed (``pieces.json``);
- `Selection`: how a shipped policy's seed was chosen (``selection.json``, its manifest).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping
from typing import TypeVar

from usv_mujoco.experiments.methods.switches import ProfileRecord
from usv_mujoco.experiments.statistics import (
    Interval,
    PairedDifference,
    interval_from_json,
    interval_json,
)
from usv_mujoco.io import read_json, write_json

R = TypeVar("R")

RATE_METRICS = ("success_rate", "goal_rate", "avoidance_rate")
"""Rates every summary reports, each with a Wilson 95% interval."""


def read_record(path: str | os.PathLike[str], from_json: Callable[[Mapping], R]) -> R:
    """The record ``from_json`` makes of the JSON file ``path``; a ValueError names the file and
    the field missing or of the wrong kind."""
    data = read_json(path)
    try:
        return from_json(data)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as err:
        raise ValueError(f"{path}: not the record this run expects ({type(err).__name__}: "
                         f"{err}); remove it to remake it") from None


def write_record(path: str | os.PathLike[str], record) -> None:
    """Write ``record.to_json()`` to ``path`` as indented, key-sorted JSON, atomically."""
    write_json(path, record.to_json())


@dataclasses.dataclass(frozen=True)
class Scenes:
    """The evaluation scenes of a task: episode i meets the scene `rollout.evaluation_seed`
    (seed, i) draws."""

    episodes: int
    """How many."""
    seed: int
    """The evaluation seed."""
    task: str = "path_planning"

    def to_json(self) -> dict[str, object]:
        """The scenes as JSON data."""
        return {"task": self.task, "episodes": self.episodes, "seed": self.seed}

    @classmethod
    def from_json(cls, data: Mapping) -> Scenes:
        """The scenes `to_json` wrote."""
        return cls(data["episodes"], data["seed"], data["task"])


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode of one method."""

    episode: int
    success: bool
    """The task's own success: path planning (goal, no collision) in the main scenes,
    avoidance or goal reaching in the sub-target scenes."""
    goal_reached: bool
    collided: bool
    path_length_m: float
    time_to_goal_s: float
    min_clearance_m: float
    steps: int

    def to_json(self) -> dict[str, object]:
        """The result as JSON data."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping) -> EpisodeResult:
        """The result `to_json` wrote."""
        return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls)})


@dataclasses.dataclass(frozen=True)
class Metrics:
    """The metrics of one method over its episodes (`evaluation.summarise`); None where no
    episode has the value (no goal reached, no finite clearance)."""

    episodes: int
    success_rate: float
    success_rate_ci: Interval
    """Wilson 95% interval of the rate (likewise the other rates')."""
    goal_rate: float
    goal_rate_ci: Interval
    avoidance_rate: float
    avoidance_rate_ci: Interval
    path_length_m: float | None
    """Mean path over the episodes that reach the goal (a collision on the way included)."""
    path_length_m_std: float | None
    path_length_successful_m: float | None
    """Mean path over the successful episodes."""
    path_length_successful_m_std: float | None
    time_to_goal_s: float | None
    min_clearance_m: float | None
    """Mean over episodes of each one's least clearance."""
    min_clearance_m_min: float | None

    def to_json(self) -> dict[str, object]:
        """The metrics as JSON data (the intervals as lists)."""
        return {f.name: interval_json(value) if f.name.endswith("_ci") else value
                for f in dataclasses.fields(self) for value in (getattr(self, f.name),)}

    @classmethod
    def from_json(cls, data: Mapping) -> Metrics:
        """The metrics `to_json` wrote (other keys, e.g. a sweep's, are left out)."""
        return cls(**{f.name: interval_from_json(data[f.name]) if f.name.endswith("_ci")
                      else data[f.name] for f in dataclasses.fields(cls)})


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Methods evaluated on the same seeded episodes of a task (`evaluation.evaluate`)."""

    task: str
    seed: int
    """The evaluation seed."""
    episodes: int
    profile: ProfileRecord
    """The profile the methods were evaluated under."""
    methods: dict[str, Metrics]
    """Each method's metrics, in the order evaluated."""
    successes: dict[str, tuple[int, ...]] | None = None
    """Per method, 1 or 0 for each episode's success, where kept (a training seed's
    evaluation, for the scene-paired tests)."""

    def to_json(self) -> dict[str, object]:
        """The evaluation as JSON data (``successes`` only where kept)."""
        data: dict[str, object] = {
            "task": self.task, "seed": self.seed, "episodes": self.episodes,
            "profile": self.profile.to_json(),
            "methods": {name: m.to_json() for name, m in self.methods.items()}}
        if self.successes is not None:
            data["successes"] = {name: list(s) for name, s in self.successes.items()}
        return data

    @classmethod
    def from_json(cls, data: Mapping) -> Evaluation:
        """The evaluation `to_json` wrote."""
        successes = data.get("successes")
        return cls(data["task"], data["seed"], data["episodes"],
                   ProfileRecord.from_json(data["profile"]),
                   {name: Metrics.from_json(m) for name, m in data["methods"].items()},
                   None if successes is None else {name: tuple(s)
                                                   for name, s in successes.items()})


@dataclasses.dataclass(frozen=True)
class ScenePaired:
    """Two methods over every (training seed, scene) pair, every seed on the same scenes."""

    reference_only: int
    """Pairs only the reference solved."""
    method_only: int
    """Pairs only the other method solved."""
    clustered: PairedDifference
    """Are these trained policies better (`statistics.scene_clustered`)."""
    crossed: PairedDifference
    """Is the training method better, over seeds and scenes (`statistics.crossed_difference`)."""


@dataclasses.dataclass(frozen=True)
class Comparison:
    """A reference method against another over the training seeds."""

    reference: str
    method: str
    mean_difference: float
    """Mean over seeds of the reference's success minus the method's."""
    seed_paired_p: float
    """Exact sign-flip p of the per-seed differences."""
    scene_paired: ScenePaired | None = None
    """The scene-paired tests, where the per-episode outcomes were kept."""

    def to_json(self) -> dict[str, object]:
        """The comparison as JSON data (the scene-paired counts keyed by each method's name;
        the names themselves are the keys the comparison is filed under)."""
        data: dict[str, object] = {"mean_difference": self.mean_difference,
                                   "seed_paired_p": self.seed_paired_p}
        if self.scene_paired is not None:
            data["scene_paired"] = {f"{self.reference}_only": self.scene_paired.reference_only,
                                    f"{self.method}_only": self.scene_paired.method_only,
                                    "clustered": self.scene_paired.clustered.to_json(),
                                    "crossed": self.scene_paired.crossed.to_json()}
        return data

    @classmethod
    def from_json(cls, data: Mapping, reference: str, method: str) -> Comparison:
        """The comparison of ``reference`` against ``method`` that `to_json` wrote (an older
        record's scene-paired McNemar pooled over seeds x scenes, a test that no longer
        stands, reads as none)."""
        scene = data.get("scene_paired")
        scene = None if scene is None or "clustered" not in scene else ScenePaired(
            scene[f"{reference}_only"], scene[f"{method}_only"],
            PairedDifference.from_json(scene["clustered"]),
            PairedDifference.from_json(scene["crossed"]))
        return cls(reference, method, data["mean_difference"], data["seed_paired_p"], scene)


@dataclasses.dataclass(frozen=True)
class TrainedSeed:
    """One training seed of a method, from its manifest."""

    seed: int
    episodes: int
    validation_success: float
    """The best greedy validation success (the shipped network's)."""
    validation_episode: int | None
    """The training episode of that validation."""
    final_training_success: float
    wall_time_s: float
    """Training wall time over every session."""

    def to_json(self) -> dict[str, object]:
        """The figures as JSON data."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping) -> TrainedSeed:
        """The figures `to_json` wrote, or those of a trained policy's manifest."""
        return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls)})


@dataclasses.dataclass(frozen=True)
class TrainJob:
    """What one method's training job made: each seed's figures, by seed, and its wall time."""

    seeds: dict[str, TrainedSeed]
    wall_time_s: float
    """The job's wall time: its longest seed's session."""

    def to_json(self) -> dict[str, object]:
        """The job's result as JSON data (a piece's result in ``pieces.json``)."""
        return {"seeds": {s: t.to_json() for s, t in self.seeds.items()},
                "wall_time_s": self.wall_time_s}

    @classmethod
    def from_json(cls, data: Mapping) -> TrainJob:
        """The result `to_json` wrote."""
        return cls({s: TrainedSeed.from_json(t) for s, t in data["seeds"].items()},
                   data["wall_time_s"])


@dataclasses.dataclass(frozen=True)
class Selection:
    """How a shipped policy's training seed was chosen."""

    by: str
    """What chose it: ``validation_success``, or the mean of a voting rule's sub-agents'."""
    seed: int
    """The chosen seed."""
    validation_success: dict[str, float]
    """Every seed's score, by seed."""

    def to_json(self) -> dict[str, object]:
        """The selection as JSON data."""
        return {"by": self.by, "seed": self.seed,
                "validation_success": dict(self.validation_success)}

    @classmethod
    def from_json(cls, data: Mapping) -> Selection:
        """The selection `to_json` wrote."""
        return cls(data["by"], data["seed"], dict(data["validation_success"]))
