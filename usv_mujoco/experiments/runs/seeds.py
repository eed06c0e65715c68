"""Training every method over several seeds, and choosing each method's policy by validation.

`train_seeds` trains each trainable method for all the training seeds together, one job per
method (`training.train_method`), the methods as independent jobs on a local process pool or as
Ray tasks (`backends.run_on`) in their dependency waves: seed s trains the whole stack into
``out/seeds/<s>/`` (its ensemble on seed s's own sub-agents). Each seed resumes from its own
checkpoint and a job is recorded as a finished piece when it ends, so an interrupted run
continues where it stopped; results are the same on either backend. `select_by_validation` then
ships, per method, the seed with the highest greedy validation success (on the validation
scenes, never the evaluation scenes; ties go to the lowest seed) into ``out/policies``; a
method with sub-agents carries the ones it was trained with in ``<method>/sub_agents/``, and
a voting rule the pair of the seed whose sub-agents validate best on average.
Shipping copies only directories and regular files: a link in a seed's policies is refused, not
followed. `across_seeds` summarises each method's evaluation success over the seeds.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import SUB_AGENTS_DIR
from usv_mujoco.experiments.runs.backends import run_on
from usv_mujoco.experiments.runs.pieces import Pieces, Settings
from usv_mujoco.experiments.runs.records import (
    Comparison,
    Evaluation,
    ScenePaired,
    Selection,
    TrainedSeed,
    TrainJob,
)
from usv_mujoco.experiments.runs.training import SeedRun, TrainingSetup, train_into
from usv_mujoco.experiments.statistics import (
    SeedSummary,
    crossed_difference,
    paired_sign_flip,
    scene_clustered,
    seed_summary,
)
from usv_mujoco.io import atomic_write_text, copy_tree, is_number, json_field, read_json
from usv_mujoco.suite.batch import SEED_MAX

DEFAULT_TRAINING_SEEDS = 8
"""Training seeds per method when ``reproduce`` trains and no count is given: a sign-flip test
over seeds needs 6 or more to reach p < 0.05 (8: p >= 2/256)."""
SELECTION = "selection"
"""Manifest field of a shipped policy: the validation success of every seed it was chosen
from, and that it was chosen by validation."""


def training_seeds(first: int, count: int) -> tuple[int, ...]:
    """The training seeds ``first, first + 1, ...`` (``count`` of them)."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"training seeds must be an integer >= 1, got {count!r}")
    if first + count - 1 > SEED_MAX:
        raise ValueError(f"training seeds {first}..{first + count - 1} pass the largest seed "
                         f"{SEED_MAX}")
    return tuple(range(first, first + count))


def seed_policies(out: Path, seed: int) -> Path:
    """Where training seed ``seed`` installs its policies."""
    return Path(out) / "seeds" / str(seed) / "policies"


def _run_dir(out: Path, seed: int, method: str) -> Path:
    return Path(out) / "seeds" / str(seed) / "training" / method


def policy_files(policies: Path, method: str) -> list[Path]:
    """The files of a trained policy, a training piece's outputs."""
    return [Path(policies) / method / name for name in ("manifest.json", "q_network.pt")]


def waves() -> tuple[tuple[str, ...], ...]:
    """The trainable methods in dependency order: each wave only uses earlier waves' methods;
    within a wave the largest budgets come first, so the pool ends its waves evenly."""
    done: set[str] = set()
    out = []
    while len(done) < len(registry.TRAINABLE):
        ready = [m for m in registry.TRAINABLE
                 if m not in done and set(registry.METHODS[m].uses) <= done]
        ready.sort(key=lambda m: -registry.METHODS[m].training.episodes)
        out.append(tuple(ready))
        done.update(ready)
    return tuple(out)


def train_job(method: str, seeds: tuple[int, ...], out: str, episodes: int | None,
              validation_episodes: int | None, command: str,
              profile: registry.Profile) -> TrainJob:
    """Train one method under ``profile`` for all ``seeds`` together (resuming their
    checkpoints), each seed on its own sub-agents; each seed's figures and the job's wall
    time."""
    runs = [SeedRun(seed, _run_dir(Path(out), seed, method), seed_policies(Path(out), seed))
            for seed in seeds]
    manifests = train_into(method, runs, TrainingSetup(
        episodes=episodes, resume=True, progress=False, command=command,
        validation_episodes=validation_episodes, profile=profile))
    return TrainJob({str(m["seed"]): TrainedSeed.from_json(m) for m in manifests},
                    max(m["session_wall_time_s"] for m in manifests))


@dataclasses.dataclass(frozen=True)
class Budget:
    """How much every training job of a run trains, and the command it records."""

    episodes: int | None = None
    """Training episodes per method (None: each method's own budget)."""
    validation_episodes: int | None = None
    """Greedy episodes per validation check (None: the training default)."""
    command: str = ""
    """The command line recorded in the manifests."""


@dataclasses.dataclass(frozen=True)
class Backend:
    """Where a run's jobs run (`backends.run_on`)."""

    name: str = "local"
    """``local`` (a process pool) or ``ray``."""
    workers: int = 1
    """Jobs at once (local processes, or Ray's parallelism)."""
    ray_address: str | None = None
    """With ``ray``: the cluster's address (None: a local Ray)."""


def train_seeds(out: Path, seeds: Sequence[int], pieces: Pieces, budget: Budget = Budget(),
                backend: Backend = Backend(),
                profile: registry.Profile = registry.PROFILES["default"],
                beside_last_wave: Sequence[Job] = ()) -> dict[str, TrainedSeed]:
    """Train every trainable method under ``profile`` for all the seeds, one job per method
    (the jobs not yet done); returns each seed's figures by ``"<seed>/<method>"``.
    ``beside_last_wave`` are more jobs run with the last wave (they may use every method but
    its own)."""
    summaries: dict[str, TrainedSeed] = {}
    episodes, validation_episodes = budget.episodes, budget.validation_episodes
    settings = {"episodes": episodes, "validation_episodes": validation_episodes,
                "seeds": list(seeds), "profile": profile.record()}
    all_waves = waves()
    for number, wave in enumerate(all_waves):
        jobs = list(beside_last_wave) if number == len(all_waves) - 1 else []
        for method in wave:
            name, label = f"train/{method}", f"train {method} ({len(seeds)} seeds together)"
            outputs = [path for seed in seeds
                       for path in policy_files(seed_policies(out, seed), method)]
            if not pieces.finished(name, settings, outputs, label=label):
                jobs.append(Job(name, settings, label, outputs, train_job,
                                (method, tuple(seeds), str(out), episodes, validation_episodes,
                                 budget.command, profile)))
        run_pieces(pieces, backend, jobs)
        for method in wave:
            for seed, trained in TrainJob.from_json(
                    pieces.result(f"train/{method}")).seeds.items():
                summaries[f"{seed}/{method}"] = trained
    return summaries


class JobResult(Protocol):
    """What a job returns: a record with its wall time, stored as its piece's result."""

    wall_time_s: float

    def to_json(self) -> dict[str, object]: ...


@dataclasses.dataclass(frozen=True)
class Job:
    """A piece of work for a backend: ``function(*args)``, recorded as piece ``name``."""

    name: str
    settings: Settings
    label: str
    outputs: list[Path]
    function: Callable[..., JobResult]
    args: tuple


def _call(function: Callable[..., JobResult], args: tuple) -> JobResult:
    return function(*args)


def run_pieces(pieces: Pieces, backend: Backend, jobs: Sequence[Job]) -> dict[str, JobResult]:
    """Run every job on ``backend`` and record each finished one as a piece (its result's
    JSON), its wall time the result's ``wall_time_s``; returns the results by piece name. A
    job's exception is raised."""
    by_call = {(job.function, job.args): job for job in jobs}
    results = {}
    for call, result in run_on(backend.name, _call, list(by_call), backend.workers,
                               backend.ray_address):
        if isinstance(result, BaseException):
            raise result
        job = by_call[call]
        pieces.record(job.name, job.settings, result.to_json(), float(result.wall_time_s),
                      job.outputs, job.label)
        results[job.name] = result
    return results


def select_by_validation(out: Path, seeds: Sequence[int]) -> dict[str, Selection]:
    """Ship each trainable method's best-validated seed into ``out/policies``, and for each
    untrained method over sub-agents (the voting rules) one seed's sub-agents, those of the seed
    with the best mean validation success of them (sub-agents of different seeds never vote
    together); returns, per method, the chosen seed and every seed's validation success."""
    target = Path(out) / "policies"
    selection: dict[str, Selection] = {}
    for method in registry.METHODS:
        entry = registry.METHODS[method]
        if entry.training is None and not entry.uses:
            continue
        scored = (method,) if entry.training is not None else entry.uses
        scores = {seed: sum(validation_success(seed_policies(out, seed) / name)
                            for name in scored) / len(scored) for seed in seeds}
        best = max(seeds, key=lambda seed: (scores[seed], -seed))
        record = Selection("validation_success" if entry.training is not None else
                           f"mean validation_success of {', '.join(entry.uses)}", best,
                           {str(seed): scores[seed] for seed in seeds})
        _install(seed_policies(out, best), method, target, record)
        selection[method] = record
    atomic_write_text(target / "selection.json",
                      json.dumps({m: s.to_json() for m, s in selection.items()}, indent=2)
                      + "\n")
    return selection


def _install(source: Path, method: str, target: Path, record: Selection) -> None:
    """Copy ``source/method`` (with the sub-agents it was trained with, those of ``source``, in
    place of any it carries; an untrained method: only those and a manifest naming them) to
    ``target/method``."""
    staging = target / f".{method}.staging"
    shutil.rmtree(staging, ignore_errors=True)
    entry = registry.METHODS[method]
    if entry.training is not None:
        copy_tree(source / method, staging, skip=(SUB_AGENTS_DIR,))
        manifest = read_json(staging / "manifest.json")
    else:
        staging.mkdir(parents=True)
        manifest = {"method": method, "sub_agents": list(entry.uses)}
    for used in entry.uses:
        copy_tree(source / used, staging / SUB_AGENTS_DIR / used)
    manifest[SELECTION] = record.to_json()
    atomic_write_text(staging / "manifest.json", json.dumps(manifest, indent=2, sort_keys=True)
                      + "\n")
    shutil.rmtree(target / method, ignore_errors=True)
    staging.rename(target / method)


def validation_success(directory: Path) -> float:
    """The validation success a trained policy's manifest records (checked: 0 to 1)."""
    path = Path(directory) / "manifest.json"
    return json_field(path, read_json(path), "validation_success",
                      lambda v: is_number(v) and 0 <= v <= 1, "a number from 0 to 1")


def across_seeds(per_seed: dict[int, Evaluation], methods: Sequence[str],
                 metric: str = "success_rate") -> dict[str, SeedSummary]:
    """Per method: ``metric`` on the evaluation scenes for every seed (``per_seed``: seed ->
    evaluation), its mean, standard deviation, range and 95% t interval."""
    return {method: seed_summary({str(seed): getattr(per_seed[seed].methods[method], metric)
                                  for seed in sorted(per_seed)}) for method in methods}


Outcomes = Mapping[str, Mapping[str, str]]
"""Per training seed (as text) and method, each evaluation scene's outcome as one character
(``1`` solved, ``0`` not): how a `SeedsRecord` keeps them."""


def outcome_text(successes: Sequence[int]) -> str:
    """Per-episode successes (1 or 0) as `Outcomes` text."""
    return "".join("1" if s else "0" for s in successes)


def paired_tests(success: Mapping[str, Mapping[str, float]], outcomes: Outcomes,
                 reference: str, methods: Sequence[str]) -> dict[str, Comparison]:
    """``reference`` against each other method of ``methods`` over the training seeds
    (``success``: seed -> method -> success rate on the evaluation scenes): the mean
    difference and the exact sign-flip p of the per-seed differences (seed-paired); where
    ``outcomes`` holds every seed's per-scene outcomes, the scene-paired tests over the seeds x
    scenes table (`statistics.scene_clustered`, `statistics.crossed_difference`)."""
    seeds = sorted(success, key=int)

    def rates(method: str) -> list[float]:
        return [success[s][method] for s in seeds]

    def table(method: str) -> list[list[int]]:
        return [[int(c) for c in outcomes[s][method]] for s in seeds]

    out = {}
    for method in methods:
        if method == reference:
            continue
        scene = None
        if outcomes and all(s in outcomes for s in seeds):
            ours, theirs = np.asarray(table(reference)), np.asarray(table(method))
            scene = ScenePaired(int((ours > theirs).sum()), int((theirs > ours).sum()),
                                scene_clustered(ours, theirs), crossed_difference(ours, theirs))
        out[method] = Comparison(
            reference, method,
            mean_difference=float(np.mean(np.subtract(rates(reference), rates(method)))),
            seed_paired_p=paired_sign_flip(rates(reference), rates(method)),
            scene_paired=scene)
    return out
