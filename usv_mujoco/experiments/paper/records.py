"""The records of a reproduction's training run, and their JSON (``seeds.json``, its pieces).

- `SeedsRecord`: every method over the training seeds, the seed each ships, the tests, the
  ablations and levers, the switching of the shipped ensemble (``seeds.json``, shipped with
  the policies as ``seeds.json`` and ``seeds_paper.json``);
- `AblationRow`: one ensemble variant over the seeds (`ablations.evaluate_ablations`);
- `AblationJob`: what one variant's training job made (a piece's result in ``pieces.json``);
- `Switching`: which sub-agent was in control when the ensemble's collisions began.

A record missing from an older ``seeds.json`` (levers, their tests) reads as empty.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.experiments.methods.switches import ProfileRecord, Setting
from usv_mujoco.experiments.runs.records import (
    Comparison,
    Metrics,
    Scenes,
    Selection,
    TrainedSeed,
)
from usv_mujoco.experiments.statistics import SeedSummary

SUMMARISED = ("success_rate", "goal_rate", "avoidance_rate", "path_length_m",
              "path_length_successful_m")
"""The metrics an `AblationRow` summarises over the seeds."""


@dataclasses.dataclass(frozen=True)
class Move:
    """The switch or lever an ensemble variant moves, and its test against the base."""

    switch: str
    value: Setting
    lever: bool
    """Whether ``switch`` is a lever (then validation chooses its value)."""
    seed_paired_p_vs_base: float
    """Exact sign-flip p of its per-seed success against the base profile's ensemble."""


@dataclasses.dataclass(frozen=True)
class AblationRow:
    """An ensemble over the training seeds: each `SUMMARISED` metric and its validation
    success; a variant's row also says what it moves (`Move`)."""

    seeds: tuple[str, ...]
    success_rate: SeedSummary
    goal_rate: SeedSummary
    avoidance_rate: SeedSummary
    path_length_m: SeedSummary
    path_length_successful_m: SeedSummary
    validation_success: SeedSummary | None = None
    """Its mean greedy validation success (what a lever is chosen by)."""
    move: Move | None = None
    """What it moves (None: the profile's own ensemble)."""

    def to_json(self) -> dict[str, object]:
        """The row as JSON data (what it moves flat beside its metrics)."""
        data: dict[str, object] = {"seeds": list(self.seeds),
                                   **{m: getattr(self, m).to_json() for m in SUMMARISED}}
        if self.validation_success is not None:
            data["validation_success"] = self.validation_success.to_json()
        if self.move is not None:
            data.update(dataclasses.asdict(self.move))
        return data

    @classmethod
    def from_json(cls, data: Mapping) -> AblationRow:
        """The row `to_json` wrote."""
        validation = data.get("validation_success")
        move = (Move(data["switch"], data["value"], data.get("lever", False),
                     data["seed_paired_p_vs_base"])
                if "switch" in data else None)
        return cls(tuple(data["seeds"]), *(SeedSummary.from_json(data[m]) for m in SUMMARISED),
                   validation_success=None if validation is None
                   else SeedSummary.from_json(validation), move=move)


@dataclasses.dataclass(frozen=True)
class ValidatedSeed:
    """One training seed of a variant's ensemble."""

    seed: int
    validation_success: float
    wall_time_s: float


@dataclasses.dataclass(frozen=True)
class AblationJob:
    """What one variant's training job made: what it retrained, each seed's validation, and
    the job's wall time."""

    retrained: tuple[str, ...]
    seeds: dict[str, ValidatedSeed]
    wall_time_s: float

    def to_json(self) -> dict[str, object]:
        """The job's result as JSON data (a piece's result in ``pieces.json``)."""
        return {"retrained": list(self.retrained),
                "seeds": {s: dataclasses.asdict(v) for s, v in self.seeds.items()},
                "wall_time_s": self.wall_time_s}

    @classmethod
    def from_json(cls, data: Mapping) -> AblationJob:
        """The result `to_json` wrote."""
        return cls(tuple(data["retrained"]),
                   {s: ValidatedSeed(v["seed"], v["validation_success"], v["wall_time_s"])
                    for s, v in data["seeds"].items()}, data["wall_time_s"])


@dataclasses.dataclass(frozen=True)
class Switching:
    """For an ensemble over the evaluation scenes: which sub-agent controls how many steps,
    and which was in control when each collision began."""

    episodes: int
    collisions_by_agent_in_control: dict[str, int]
    collisions_within_2_steps_of_a_switch: int
    """Collisions that began within two steps of the main agent's last switch."""
    share_of_steps_by_agent: dict[str, float]

    def to_json(self) -> dict[str, object]:
        """The figures as JSON data."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping) -> Switching:
        """The figures `to_json` wrote."""
        return cls(data["episodes"], dict(data["collisions_by_agent_in_control"]),
                   data["collisions_within_2_steps_of_a_switch"],
                   dict(data["share_of_steps_by_agent"]))


REFERENCE = "ensemble"
"""The method every comparison of a `SeedsRecord` tests the others against."""


@dataclasses.dataclass(frozen=True)
class SeedsRecord:
    """A training run over several seeds, as ``seeds.json`` holds it."""

    profile: ProfileRecord
    training_seeds: tuple[int, ...]
    evaluation: Scenes
    across_seeds: dict[str, SeedSummary]
    """Each trained paper method's evaluation success over the seeds."""
    per_seed: dict[str, dict[str, Metrics]]
    """Each seed's metrics of each method, by seed (as text) and method."""
    ensemble_against: dict[str, Comparison]
    """The ensemble against each other trained method, by that method."""
    selection: dict[str, Selection]
    """The seed each method ships, and why."""
    training: dict[str, TrainedSeed]
    """Each training seed of each method, by ``<seed>/<method>``."""
    ablations: dict[str, AblationRow] = dataclasses.field(default_factory=dict)
    """The profile's own ensemble and each variant's, by name."""
    levers_chosen: dict[str, Setting] = dataclasses.field(default_factory=dict)
    """The value validation chose of each lever tried."""
    chosen_levers_against: dict[str, dict[str, Comparison]] = dataclasses.field(
        default_factory=dict)
    """Each chosen lever variant's ensemble against each baseline, by variant and method."""
    switching: Switching | None = None
    """The shipped ensemble's switching."""
    outcomes: dict[str, dict[str, str]] = dataclasses.field(default_factory=dict)
    """Each seed's per-scene outcomes of each trained method (`seeds.Outcomes`): what the
    scene-paired tests are computed from (empty in a record made before they were kept)."""

    def to_json(self) -> dict[str, object]:
        """The record as JSON data, in ``seeds.json``'s schema."""
        return {
            "profile": self.profile.to_json(),
            "training_seeds": list(self.training_seeds),
            "evaluation": self.evaluation.to_json(),
            "across_seeds": {m: s.to_json() for m, s in self.across_seeds.items()},
            "per_seed": {s: {m: x.to_json() for m, x in methods.items()}
                         for s, methods in self.per_seed.items()},
            "ensemble_against": {m: c.to_json() for m, c in self.ensemble_against.items()},
            "selection": {m: s.to_json() for m, s in self.selection.items()},
            "training": {k: t.to_json() for k, t in self.training.items()},
            "ablations": {n: r.to_json() for n, r in self.ablations.items()},
            "levers_chosen": dict(self.levers_chosen),
            "chosen_levers_against": {n: {m: c.to_json() for m, c in tests.items()}
                                      for n, tests in self.chosen_levers_against.items()},
            "switching": None if self.switching is None else self.switching.to_json(),
            "outcomes": {s: dict(methods) for s, methods in self.outcomes.items()},
        }

    @classmethod
    def from_json(cls, data: Mapping) -> SeedsRecord:
        """The record `to_json` wrote (or an older one, without the levers' records)."""
        switching = data.get("switching")
        return cls(
            profile=ProfileRecord.from_json(data["profile"]),
            training_seeds=tuple(data["training_seeds"]),
            evaluation=Scenes.from_json(data["evaluation"]),
            across_seeds={m: SeedSummary.from_json(s) for m, s in data["across_seeds"].items()},
            per_seed={s: {m: Metrics.from_json(x) for m, x in methods.items()}
                      for s, methods in data["per_seed"].items()},
            ensemble_against={m: Comparison.from_json(c, REFERENCE, m)
                              for m, c in data["ensemble_against"].items()},
            selection={m: Selection.from_json(s) for m, s in data["selection"].items()},
            training={k: TrainedSeed.from_json(t) for k, t in data["training"].items()},
            ablations={n: AblationRow.from_json(r)
                       for n, r in data.get("ablations", {}).items()},
            levers_chosen=dict(data.get("levers_chosen", {})),
            chosen_levers_against={
                n: {m: Comparison.from_json(c, n, m) for m, c in tests.items()}
                for n, tests in data.get("chosen_levers_against", {}).items()},
            switching=None if switching is None else Switching.from_json(switching),
            outcomes={s: dict(methods) for s, methods in data.get("outcomes", {}).items()},
        )


SEEDS_FILE = "seeds.json"
"""Written by a training run (and shipped with the policies): per-seed figures and selection."""
COMPARED_SEEDS_FILE = "seeds_paper.json"
"""Shipped beside the policies: the paper profile's training record (`SEEDS_FILE` of its
``reproduce --train --profile paper`` run), so the main job's report leads with both profiles."""
SHIPPED_RECORDS = {"default": SEEDS_FILE, "paper": COMPARED_SEEDS_FILE}
"""The training record of each named profile's shipped policies, in the default profile's
shipped directory (`loaders.SHIPPED_DIRS`); the report leads with them in this order."""


def shipped_record(profile: str) -> Path:
    """The training record of the policies shipped for ``profile`` (a name; a variant reads its
    named profile's)."""
    return default_policies_dir() / SHIPPED_RECORDS[profile.split(" with ", 1)[0]]
