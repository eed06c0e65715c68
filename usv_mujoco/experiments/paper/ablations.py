"""What each reading does to the ensemble: one switch at a time, measured on the same scenes.

The variants of a run's profile (`ablation_profiles`) set one switch each to the other named
profile's value, for every switch that bears on the ensemble or its sub-agents; with levers
(`lever_profiles`) also each value tried of each of the ensemble's `registry.Levers`, chosen
afterwards by validation success only (`chosen_levers`). For every
training seed a variant retrains what the switch bears on (a sub-agent, then the ensemble on
it; or the ensemble alone) with the same budget, the other sub-agent copied from that seed's
own policies, all seeds of a variant together (`training.train_method`); then the ensembles
are evaluated on the main scene's evaluation scenes like the methods. `switching` measures,
for an ensemble, which sub-agent was in control when a collision began and how many steps
after the main agent's last switch. The report tabulates both (`report.py`).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.switches import Setting
from usv_mujoco.experiments.paper.records import (
    SUMMARISED,
    AblationJob,
    AblationRow,
    Move,
    Switching,
    ValidatedSeed,
)
from usv_mujoco.experiments.runs import evaluation
from usv_mujoco.experiments.runs.pieces import Pieces, policy_fingerprint
from usv_mujoco.experiments.runs.records import Comparison, Evaluation, Metrics, Scenes, read_record
from usv_mujoco.experiments.runs.rollout import evaluation_seed, make_batch, run_episodes
from usv_mujoco.experiments.runs.seeds import Budget, Job, policy_files, seed_policies
from usv_mujoco.experiments.runs.training import SeedRun, TrainingSetup, train_into
from usv_mujoco.experiments.statistics import SeedSummary, paired_sign_flip, seed_summary
from usv_mujoco.io import copy_tree, write_json

ENSEMBLE = "ensemble"


_STACK = (*registry.METHODS[ENSEMBLE].uses, ENSEMBLE)
"""The ensemble and the sub-agents it is trained on."""


def ablation_profiles(base: registry.Profile) -> dict[str, registry.Profile]:
    """The one-switch variants of ``base``, by switch: each switch that bears on the ensemble
    or its sub-agents, set to the other named profile's value (from ``paper`` towards
    ``default``, from any other profile towards ``paper``)."""
    other = registry.PROFILES["default" if base.name == "paper" else "paper"]
    ours = base.switches()
    bearing = {s for name in _STACK for s in base.bearing_on(name)}
    return {switch: base.with_switch(switch, value)
            for switch, value in other.switches().items()
            if switch in bearing and value != ours[switch]}


def lever_profiles(base: registry.Profile) -> dict[str, registry.Profile]:
    """The one-lever variants of ``base``, by ``<lever>=<value>``: each value of
    `registry.LEVER_VALUES` other than ``base``'s."""
    ours = base.settings()
    return {f"{lever}={value}": base.with_switch(lever, value)
            for lever, values in registry.LEVER_VALUES.items()
            for value in values if value != ours[lever]}


def variant_profiles(base: registry.Profile, levers: bool) -> dict[str, registry.Profile]:
    """The variants a run trains, by key (its directory and piece name): the ablations, then
    (``levers``) the lever values."""
    return {**ablation_profiles(base), **(lever_profiles(base) if levers else {})}


def _switch(key: str) -> str:
    """The switch or lever a variant key moves."""
    return key.split("=", 1)[0]


def retrained(base: registry.Profile, switch: str) -> tuple[str, ...]:
    """What a variant retrains: the sub-agents ``switch`` bears on, then the ensemble."""
    return (*(name for name in registry.METHODS[ENSEMBLE].uses
              if switch in base.bearing_on(name)), ENSEMBLE)


def _root(out: Path, switch: str, seed: int) -> Path:
    return Path(out) / "ablations" / switch / str(seed)


def _policies(out: Path, switch: str, seed: int) -> Path:
    return _root(out, switch, seed) / "policies"


def ablation_job(base: registry.Profile, key: str, seeds: tuple[int, ...], out: str,
                 episodes: int | None, validation_episodes: int | None,
                 command: str) -> AblationJob:
    """Train the variant ``key`` of ``base`` (`variant_profiles`) for all ``seeds`` together:
    what it retrains in order, each seed's other sub-agents copied afresh from its own
    policies (a rerun after they were retrained uses the new ones); each seed's summary, the
    job's wall time."""
    variant = variant_profiles(base, levers=True)[key]
    methods = retrained(base, _switch(key))
    runs = {name: [] for name in methods}
    for seed in seeds:
        policies = _policies(Path(out), key, seed)
        for used in registry.METHODS[ENSEMBLE].uses:
            if used not in methods:
                shutil.rmtree(policies / used, ignore_errors=True)
                copy_tree(seed_policies(Path(out), seed) / used, policies / used)
        for name in methods:
            runs[name].append(SeedRun(seed, _root(Path(out), key, seed) / "training" / name,
                                      policies))
    setup = TrainingSetup(episodes=episodes, resume=True, progress=False, command=command,
                          validation_episodes=validation_episodes, profile=variant)
    wall = 0.0
    for name in methods:
        manifests = train_into(name, runs[name], setup)
        wall += max(m["session_wall_time_s"] for m in manifests)
    return AblationJob(methods, {str(m["seed"]): ValidatedSeed(
        m["seed"], m["validation_success"], m["wall_time_s"]) for m in manifests}, wall)


def ablation_jobs(out: Path, seeds: Sequence[int], pieces: Pieces, base: registry.Profile,
                  budget: Budget, levers: bool = False) -> list[Job]:
    """The jobs that train every variant of ``base`` (`variant_profiles`) for all the seeds,
    one per variant (those not yet done); they need the seeds' sub-agents, so they run beside
    the main agents' wave."""
    jobs = []
    episodes, validation_episodes = budget.episodes, budget.validation_episodes
    for key, variant in variant_profiles(base, levers).items():
        settings = {"episodes": episodes, "validation_episodes": validation_episodes,
                    "seeds": list(seeds), "profile": variant.record()}
        piece, label = f"ablation/{key}", f"ablation {variant.name} ({len(seeds)} seeds)"
        outputs = [path for seed in seeds for name in retrained(base, _switch(key))
                   for path in policy_files(_policies(out, key, seed), name)]
        if not pieces.finished(piece, settings, outputs, label=label):
            jobs.append(Job(piece, settings, label, outputs, ablation_job,
                            (base, key, tuple(seeds), str(out), episodes,
                             validation_episodes, budget.command)))
    return jobs


def evaluate_ablations(out: Path, seeds: Sequence[int], scenes: Scenes,
                       workers: int | None, base: registry.Profile, pieces: Pieces,
                       base_success: Mapping[str, float | None],
                       levers: bool = False) -> dict[str, AblationRow]:
    """Each variant's ensembles on the evaluation ``scenes``, by the variant's name: per seed,
    mean and spread, their validation success (what a lever is chosen by) and the seed-paired
    sign-flip p against ``base_success`` (the base profile's ensemble, by seed)."""
    rows: dict[str, AblationRow] = {}
    for key, variant in variant_profiles(base, levers).items():
        per_seed = {str(s): _evaluate_variant(out, key, variant, s, scenes, workers, pieces)
                    for s in seeds}
        trained = AblationJob.from_json(pieces.result(f"ablation/{key}")).seeds
        ordered = sorted(per_seed, key=int)
        switch = _switch(key)
        move = Move(switch, variant.settings()[switch], switch in registry.LEVER_VALUES,
                    paired_sign_flip([per_seed[s].success_rate for s in ordered],
                                     [base_success[s] for s in ordered]))
        rows[variant.name] = summarise_seeds(
            per_seed, {s: trained[s].validation_success for s in ordered}, move)
    return rows


def _evaluate_variant(out: Path, key: str, variant: registry.Profile, training_seed: int,
                      scenes: Scenes, workers: int | None,
                      pieces: Pieces) -> Metrics:
    """Variant ``key``'s ensemble of one training seed on the evaluation scenes (a piece,
    redone when its policies or the scenes change): its metrics."""
    policies = _policies(out, key, training_seed)
    path = _root(out, key, training_seed) / "evaluation_path_planning.json"

    def make() -> None:
        report, _ = evaluation.evaluate(
            [ENSEMBLE], episodes=scenes.episodes, seed=scenes.seed, workers=workers,
            source=evaluation.PolicySource(policies, under=variant))
        write_json(path, report.to_json())

    settings = {"episodes": scenes.episodes, "seed": scenes.seed, "profile": variant.record(),
                "policies": policy_fingerprint(policies)}
    pieces.run(f"evaluate_ablation/{key}/{training_seed}", settings, [path], make,
               label=f"evaluate {variant.name}, seed {training_seed}")
    return read_record(path, Evaluation.from_json).methods[ENSEMBLE]


def chosen_levers(rows: Mapping[str, AblationRow], base: AblationRow) -> dict[str, Setting]:
    """Per lever, the value with the best mean validation success among ``base`` (the
    profile's own ensemble, at every lever's default) and the rows of `evaluate_ablations`
    that move it: what validation alone chooses."""
    defaults = registry.Levers()
    chosen: dict[str, Setting] = {}
    for lever in registry.LEVER_VALUES:
        tried = {getattr(defaults, lever): base.validation_success.mean,
                 **{row.move.value: row.validation_success.mean for row in rows.values()
                    if row.move is not None and row.move.lever and row.move.switch == lever}}
        if len(tried) > 1:
            chosen[lever] = max(tried, key=lambda value: tried[value])
    return chosen


def chosen_against(rows: Mapping[str, AblationRow], chosen: Mapping[str, Setting],
                   per_seed: Mapping[str, Mapping[str, Metrics]],
                   methods: Sequence[str]) -> dict[str, dict[str, Comparison]]:
    """Each chosen lever value other than its default: its ensembles against each of
    ``methods`` (``per_seed``: seed -> each method's metrics) over the training seeds, the mean
    success difference and the exact sign-flip p, by the variant's name."""
    defaults = registry.Levers()
    out: dict[str, dict[str, Comparison]] = {}
    for name, row in rows.items():
        move = row.move
        if not (move is not None and move.lever and chosen.get(move.switch) == move.value
                and move.value != getattr(defaults, move.switch)):
            continue
        ours = [row.success_rate.by_seed[s] for s in row.seeds]
        out[name] = {}
        for method in methods:
            theirs = [per_seed[s][method].success_rate for s in row.seeds]
            out[name][method] = Comparison(
                name, method, mean_difference=float(np.mean(np.subtract(ours, theirs))),
                seed_paired_p=paired_sign_flip(ours, theirs))
    return out


def summarise_seeds(per_seed: Mapping[str, Metrics],
                    validation: Mapping[str, float] | None = None,
                    move: Move | None = None) -> AblationRow:
    """An ensemble's row over seeds (``per_seed``: seed -> its metrics): `statistics.seed_summary`
    of each `records.SUMMARISED` metric and of its ``validation`` success by seed, if given."""
    summaries: dict[str, SeedSummary] = {
        metric: seed_summary({s: getattr(m, metric) for s, m in per_seed.items()})
        for metric in SUMMARISED}
    return AblationRow(tuple(sorted(per_seed, key=int)), **summaries,
                       validation_success=None if validation is None
                       else seed_summary(validation), move=move)


def switching(policies: Path, episodes: int, seed: int,
              under: registry.Profile) -> Switching:
    """For the ensemble in ``policies`` (under profile ``under``), over the evaluation scenes:
    the share of steps each sub-agent controls, the collisions by the sub-agent in control
    when they began, and how many began within two steps of the main agent's last switch."""
    policy = registry.load_policy(ENSEMBLE, policies, seed=seed, under=under)
    names = registry.METHODS[ENSEMBLE].choice_names
    batch = make_batch("path_planning", evaluation.NUM_ENVS, terminate_on_collision=False,
                       profile=under.scenes)
    played = run_episodes(batch, policy, [evaluation_seed(seed, i) for i in range(episodes)],
                          choices=True)
    by_agent = dict.fromkeys(names, 0)
    since = []
    for episode in played:
        choices, step = episode.choices, episode.collision_step
        if step is None or step >= len(choices):
            continue
        active = choices[step]
        by_agent[names[active]] += 1
        start = step
        while start > 0 and choices[start - 1] == active:
            start -= 1
        since.append(step - start)
    control = np.concatenate([np.asarray(episode.choices) for episode in played])
    return Switching(episodes, by_agent, int(sum(s <= 2 for s in since)),
                     {name: float(np.mean(control == k)) for k, name in enumerate(names)})
