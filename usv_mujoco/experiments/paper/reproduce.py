"""The main job: reproduce the paper's Tables 3 and 4 with physics and write a report.

``usv-mujoco reproduce --out DIR`` evaluates every method with the shipped policies (or, with
``--train``, trains everything from scratch first) on ``path_planning`` and the
beyond-the-paper variants, draws trajectories of the same scenes for every method, writes HTML
replays, and puts it all in ``DIR/report.md``. Each piece is recorded in ``DIR/pieces.json``
with the settings that produced it, the digests of the policies it used and of the files it
made; rerunning with the same ``--out`` reuses finished pieces whose inputs and outputs are
unchanged (`pieces.Pieces`).
"""

from __future__ import annotations

import csv
import dataclasses
import shlex
from pathlib import Path

from usv_mujoco import suite
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.experiments.paper import ablations
from usv_mujoco.experiments.paper.records import (
    REFERENCE,
    SEEDS_FILE,
    SHIPPED_RECORDS,
    SeedsRecord,
    shipped_record,
)
from usv_mujoco.experiments.paper.report import ReportPieces, report_markdown
from usv_mujoco.experiments.runs import evaluation, seeds
from usv_mujoco.experiments.runs.backends import check_workers
from usv_mujoco.experiments.runs.pieces import Pieces, policy_fingerprint
from usv_mujoco.experiments.runs.records import (
    EpisodeResult,
    Evaluation,
    Scenes,
    read_record,
    write_record,
)
from usv_mujoco.experiments.runs.rollout import check_seed, evaluation_seed
from usv_mujoco.io import (
    atomic_write_text,
    json_field,
    locked_directory,
    read_json,
    write_json,
)
from usv_mujoco.suite.batch import SEED_MAX, is_seed

TRAINED_PAPER_METHODS = tuple(m for m in registry.PAPER_METHODS
                              if registry.trained_policies([m]))
"""The paper's methods that depend on training (all but the A* + ORCA planner)."""
VARIANTS = tuple(task for _, task in suite.BEYOND_PAPER)
"""The beyond-the-paper variants of the main scene: ocean current, noisy sensing, wind,
waves and both."""
TRAJECTORY_SCENES = 3
"""Episodes drawn per method in the trajectory figures (the paper shows 3 and 4)."""


@dataclasses.dataclass(frozen=True)
class ReproduceConfig:
    """Settings of one reproduction run."""

    out: Path
    """Output directory."""
    episodes: int = 1000
    """Evaluation episodes on path_planning."""
    variant_episodes: int = 200
    """Evaluation episodes on each beyond-the-paper variant."""
    seed: int = 0
    """Evaluation seed (episode i of every method uses the scene seeded by (seed, i))."""
    train: bool = False
    """Train every method from scratch first instead of using the shipped policies."""
    training_seeds: int | None = None
    """With ``train``: training seeds per method (``seed``, ``seed + 1``, ...; default
    `seeds.DEFAULT_TRAINING_SEEDS`); each method ships its best-validated seed."""
    backend: str = "local"
    """Where training jobs run: ``local`` (process pool) or ``ray``."""
    ray_address: str | None = None
    """With the ray backend: the cluster's address (None: a local Ray)."""
    train_episodes: int | None = None
    """Override every method's training budget (default: the paper's); a lever that scales a
    budget (``sub_agent_episodes``) scales the override alike."""
    validation_episodes: int | None = None
    """Greedy episodes per validation check while training (default: the methods' own)."""
    workers: int | None = None
    """Evaluation worker processes (default: all cores)."""
    replays: int = 1
    """HTML replays of the first K episodes per method."""
    progress: bool = True
    """Show progress bars."""
    command: str = ""
    """The command line, for the report."""
    profile: str = "default"
    """The profile (`registry.PROFILES`) everything is trained and evaluated under; policies
    trained under another one are refused."""
    ablations: bool = True
    """With ``train``: also train the one-switch variants of the ensemble
    (`ablations.ablation_profiles`)."""
    levers: bool = False
    """With ``train``: also train the ensemble at each value of each lever
    (`ablations.lever_profiles`) and say which value validation chooses."""
    compare: Path | None = None
    """Another training reproduction's directory (under the other profile): the report leads
    with both profiles' across-seed results."""


def _train_all(config: ReproduceConfig, pieces: Pieces) -> Path:
    """Train every method over the training seeds, evaluate each seed's policies, and ship
    each method's best-validated seed into ``out/policies``; returns that directory."""
    out = Path(config.out)
    chosen = _training_seeds(config)
    profile = registry.profile(config.profile)
    budget = seeds.Budget(config.train_episodes, config.validation_episodes, config.command)
    variants = (ablations.ablation_jobs(out, chosen, pieces, profile, budget, config.levers)
                if config.ablations else [])
    backend = seeds.Backend(config.backend, check_workers(config.workers), config.ray_address)
    training = seeds.train_seeds(out, chosen, pieces, budget, backend, profile,
                                 beside_last_wave=variants)
    per_seed = {seed: _evaluate_seed(config, pieces, seed) for seed in chosen}
    selection = seeds.select_by_validation(out, chosen)
    shipped = ablations.summarise_seeds(
        {str(seed): per_seed[seed].methods[REFERENCE] for seed in chosen},
        {str(seed): training[f"{seed}/{REFERENCE}"].validation_success for seed in chosen})
    variants = (ablations.evaluate_ablations(
        out, chosen, Scenes(config.episodes, config.seed), config.workers, profile,
        pieces, shipped.success_rate.by_seed, config.levers) if config.ablations else {})
    levers = ablations.chosen_levers(variants, shipped)
    metrics = {str(seed): per_seed[seed].methods for seed in chosen}
    outcomes = {str(seed): {m: seeds.outcome_text(per_seed[seed].successes[m])
                            for m in TRAINED_PAPER_METHODS} for seed in chosen}
    write_record(out / SEEDS_FILE, SeedsRecord(
        profile=profile.summary(),
        training_seeds=tuple(chosen),
        evaluation=Scenes(config.episodes, config.seed, "path_planning"),
        across_seeds=seeds.across_seeds(per_seed, TRAINED_PAPER_METHODS),
        per_seed=metrics,
        ensemble_against=seeds.paired_tests(
            {s: {m: x.success_rate for m, x in methods.items()} for s, methods in metrics.items()},
            outcomes, REFERENCE, TRAINED_PAPER_METHODS),
        selection=selection,
        training=training,
        ablations={f"{REFERENCE} ({profile.name} profile)": shipped, **variants},
        levers_chosen=levers,
        chosen_levers_against=ablations.chosen_against(
            variants, levers, metrics, [m for m in TRAINED_PAPER_METHODS if m != REFERENCE]),
        switching=ablations.switching(out / "policies", config.episodes, config.seed,
                                      profile),
        outcomes=outcomes,
    ))
    return out / "policies"


def _evaluate_seed(config: ReproduceConfig, pieces: Pieces, seed: int) -> Evaluation:
    """The trained paper methods of one training seed on the main scene's evaluation scenes,
    with each episode's success (for the scene-paired tests)."""
    out = Path(config.out)
    policies = seeds.seed_policies(out, seed)
    path = out / "seeds" / str(seed) / "evaluation_path_planning.json"

    def make() -> None:
        report, results = evaluation.evaluate(
            TRAINED_PAPER_METHODS, episodes=config.episodes, seed=config.seed,
            workers=config.workers, progress=config.progress,
            source=evaluation.PolicySource(policies, under=config.profile),
        )
        write_record(path, dataclasses.replace(report, successes={
            method: tuple(int(r.success) for r in rows) for method, rows in results.items()}))

    settings = {"episodes": config.episodes, "seed": config.seed, "profile": config.profile,
                "policies": policy_fingerprint(policies)}
    pieces.run(f"evaluate_seed/{seed}", settings, [path], make,
               label=f"evaluate seed {seed}'s policies ({config.episodes} episodes)")
    return read_record(path, Evaluation.from_json)


def _learning_curves(config: ReproduceConfig, policies: Path) -> None:
    """The training records' curves: of each shipped policy's own training run."""
    out = Path(config.out)
    curves = {}
    for method in registry.TRAINABLE:
        metrics = policies / method / "metrics.csv"
        if config.train:  # the seed becomes a path: an integer in range, nothing else
            manifest = policies / method / "manifest.json"
            seed = json_field(manifest, read_json(manifest), "seed", is_seed,
                              f"an integer from 0 to {SEED_MAX}")
            metrics = out / "seeds" / str(seed) / "training" / method / "metrics.csv"
        if metrics.exists():
            with metrics.open() as f:
                curves[method] = list(csv.DictReader(f))
    if curves:
        from usv_mujoco.experiments.paper.plots import learning_curves_figure

        learning_curves_figure(curves, out / "learning_curves.png")


def _evaluate_all(config: ReproduceConfig, pieces: Pieces, policies: Path,
                  fingerprint: dict[str, str]) -> dict[str, Evaluation]:
    """Evaluate every paper method on the main scene and its variants; returns the reports."""
    out = Path(config.out)
    reports: dict[str, Evaluation] = {}
    methods = registry.PAPER_METHODS
    for task, episodes in (("path_planning", config.episodes),
                           *((v, min(config.variant_episodes, config.episodes))
                             for v in VARIANTS)):
        path = out / f"evaluation_{task}.json"
        per_episode = out / f"episodes_{task}.json"

        def make(task=task, episodes=episodes, path=path, per_episode=per_episode) -> None:
            report, results = evaluation.evaluate(
                methods, episodes=episodes, seed=config.seed, task=task,
                workers=config.workers, progress=config.progress,
                source=evaluation.PolicySource(policies, under=config.profile),
            )
            write_record(path, report)
            write_json(per_episode, episodes_json(results))

        settings = {"episodes": episodes, "seed": config.seed, "profile": config.profile,
                    "policies": fingerprint}
        pieces.run(f"evaluate/{task}", settings, [path, per_episode], make,
                   label=f"evaluate {task} ({episodes} episodes x {len(methods)} methods)")
        reports[task] = read_record(path, Evaluation.from_json)
    return reports


def episodes_json(results: dict[str, list[EpisodeResult]]) -> dict[str, object]:
    """Each method's per-episode results as JSON data (``episodes_<task>.json``)."""
    return {method: [r.to_json() for r in rows] for method, rows in results.items()}


def episodes_from_json(data: dict) -> dict[str, list[EpisodeResult]]:
    """The per-episode results `episodes_json` wrote."""
    return {method: [EpisodeResult.from_json(r) for r in rows] for method, rows in data.items()}


def _figures(config: ReproduceConfig, pieces: Pieces, policies: Path,
             fingerprint: dict[str, str]) -> dict[str, Path]:
    """Trajectories of the same scenes for the methods of each of the paper's tables."""
    out = Path(config.out)
    figures = {"table3": out / "trajectories_table3.png",
               "table4": out / "trajectories_table4.png"}

    def make() -> None:
        from usv_mujoco.experiments.paper.plots import trajectory_figure
        from usv_mujoco.experiments.runs.replays import play_and_record

        recordings = {
            method: [play_and_record(method, "path_planning", evaluation_seed(config.seed, i),
                                     policies, config.profile)
                     for i in range(TRAJECTORY_SCENES)]
            for method in registry.PAPER_METHODS
        }
        for number, title in ((3, "Ensemble methods on the same three scenes (cf. the "
                                  "paper's Fig. 12)"),
                              (4, "Path-planning methods on the same scenes (cf. the paper's "
                                  "Fig. 13)")):
            rows = registry.paper_table(number)
            trajectory_figure({m: recordings[m] for m in rows}, figures[f"table{number}"], title)

    settings = {"seed": config.seed, "profile": config.profile, "policies": fingerprint,
                "scenes": TRAJECTORY_SCENES}
    pieces.run("figures", settings, list(figures.values()), make, label="trajectory figures")
    return figures


def _replays(config: ReproduceConfig, pieces: Pieces, policies: Path,
             fingerprint: dict[str, str]) -> list[Path]:
    """HTML replays of the first ``config.replays`` episodes of every paper method."""
    out = Path(config.out)
    paths = [out / "replays" / f"{m}_episode{i}.html"
             for m in registry.PAPER_METHODS for i in range(config.replays)]

    def make() -> None:
        from usv_mujoco.experiments.runs.replays import replay_to_html

        (out / "replays").mkdir(exist_ok=True)
        for method in registry.PAPER_METHODS:
            for i in range(config.replays):
                replay_to_html(method, "path_planning", evaluation_seed(config.seed, i),
                               out / "replays" / f"{method}_episode{i}.html", policies,
                               config.profile)

    settings = {"seed": config.seed, "profile": config.profile, "policies": fingerprint,
                "replays": config.replays}
    pieces.run("replays", settings, paths, make, label="HTML replays")
    return paths


def run(config: ReproduceConfig) -> Path:
    """Run every piece (reusing finished ones) and write ``report.md``; returns its path.

    The run holds the lock of ``config.out`` (`locked_directory`): a second reproduction into
    the same directory fails at once.
    """
    check_seed(config.seed)
    registry.profile(config.profile)
    if config.compare is not None:
        compared_record(config)
    if config.replays < 0:
        raise ValueError(f"replays must be >= 0, got {config.replays}")
    if config.train:
        _training_seeds(config)  # before the output directory is made
    with locked_directory(config.out, subdirs=("replays",)):
        _check_out_profile(config)
        return _run(config)


PROFILE_FILE = "profile.json"
"""Names the profile a report directory was made under."""


def _check_out_profile(config: ReproduceConfig) -> None:
    """Record the run's profile in ``out``, or refuse a directory made under another one."""
    path = Path(config.out) / PROFILE_FILE
    if path.exists():
        made = read_json(path).get("name")
        if made != config.profile:
            raise ValueError(f"{config.out} holds a reproduction under profile {made!r}, not "
                             f"{config.profile!r}: give another --out")
    else:
        write_json(path, registry.profile(config.profile).record())


def _run(config: ReproduceConfig) -> Path:
    out = Path(config.out)
    pieces = Pieces(out / "pieces.json")
    policies = _train_all(config, pieces) if config.train else default_policies_dir(config.profile)
    fingerprint = policy_fingerprint(policies)
    _learning_curves(config, policies)
    reports = _evaluate_all(config, pieces, policies, fingerprint)
    figures = _figures(config, pieces, policies, fingerprint)
    replay_paths = _replays(config, pieces, policies, fingerprint)
    episodes = read_record(out / "episodes_path_planning.json", episodes_from_json)
    trained = out / SEEDS_FILE if config.train else shipped_record(config.profile)
    report_path = out / "report.md"
    atomic_write_text(report_path, report_markdown(config, ReportPieces(
        reports, episodes, pieces.walls, figures, replay_paths, policies, out,
        read_record(trained, SeedsRecord.from_json) if trained.exists() else None,
        _leads(config, policies),
    )))
    return report_path


def _leads(config: ReproduceConfig, policies: Path) -> list[tuple[SeedsRecord, str]]:
    """The across-seed records the report leads with, each with its success-against-path
    figure drawn into ``out``: this run's (or, without training, the training records of both
    profiles' shipped policies, `SHIPPED_RECORDS`), then the compared run's."""
    from usv_mujoco.experiments.paper.plots import success_path_figure

    if config.train:
        records = [read_record(Path(config.out) / SEEDS_FILE, SeedsRecord.from_json)]
    else:
        found = [shipped_record(name) for name in SHIPPED_RECORDS]
        records = [read_record(p, SeedsRecord.from_json) for p in found
                   if p.is_file() and "per_seed" in read_json(p)]
    if config.compare is not None:
        records.append(compared_record(config))
    leads = []
    for record in records:
        name = record.profile.name
        figure = f"success_vs_path_{name}.png"
        success_path_figure(record.per_seed, list(record.across_seeds),
                            Path(config.out) / figure,
                            f"Profile {name}: each training seed on the evaluation scenes")
        leads.append((record, figure))
    return leads


def compared_record(config: ReproduceConfig) -> SeedsRecord:
    """The compared run's across-seed record; ValueError unless it is a training run under
    another profile, on the same evaluation scenes."""
    path = Path(config.compare) / SEEDS_FILE
    if not path.is_file():
        raise ValueError(f"--compare {config.compare}: no {SEEDS_FILE} there (give the --out "
                         f"of a reproduce --train run)")
    data = read_json(path)
    if "per_seed" not in data or "profile" not in data:
        raise ValueError(f"--compare {config.compare}: {SEEDS_FILE} predates profiles; rerun "
                         f"that reproduction to update it")
    record = read_record(path, SeedsRecord.from_json)
    if record.profile.name == config.profile:
        raise ValueError(f"--compare {config.compare} is a run under the same profile "
                         f"{config.profile!r}; compare with the other one")
    wanted = Scenes(config.episodes, config.seed, "path_planning")
    if record.evaluation != wanted:
        raise ValueError(f"--compare {config.compare} was evaluated on "
                         f"{record.evaluation.to_json()}, not on this run's scenes "
                         f"{wanted.to_json()}")
    return record


def _training_seeds(config: ReproduceConfig) -> tuple[int, ...]:
    """The training seeds of a ``train`` run (ValueError if they pass the largest seed)."""
    return seeds.training_seeds(config.seed, config.training_seeds or seeds.DEFAULT_TRAINING_SEEDS)


def command_line(argv: list[str]) -> str:
    """The command as typed, for the report."""
    return shlex.join(["usv-mujoco", *argv])
