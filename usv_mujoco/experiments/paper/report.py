"""The reproduction report: Markdown tables beside the paper's, paired tests, figures, runs.

The sections over training seeds (each profile's lead, the across-seed table, ablations and
levers) are `seeds_report`'s."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.readings import readings_table
from usv_mujoco.experiments.paper.records import SeedsRecord
from usv_mujoco.experiments.paper.seeds_report import across_seeds_section, profile_lead
from usv_mujoco.experiments.runs.records import EpisodeResult, Evaluation, Metrics
from usv_mujoco.experiments.statistics import mcnemar_exact
from usv_mujoco.io import read_json

MAIN_TASK = "path_planning"


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("usv-mujoco", "mujoco", "dm-control", "torch", "numpy", "meshcat", "filterpy"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _fmt_rate(metrics: Metrics, name: str) -> str:
    lo, hi = getattr(metrics, f"{name}_ci")
    return f"{100 * getattr(metrics, name):.1f} [{100 * lo:.0f}, {100 * hi:.0f}]"


def _fmt_len(metrics: Metrics, key: str = "path_length_m") -> str:
    if getattr(metrics, key) is None:
        return "-"
    std = getattr(metrics, f"{key}_std")
    return f"{getattr(metrics, key):.2f}" + ("" if std is None else f" ± {std:.2f}")


def _table(report: Evaluation, rows: tuple[str, ...]) -> str:
    lines = [
        "| method | path planning % (paper) | goal % (paper) | no collision % (paper) "
        "| path m, goal reached (paper) | path m, successful | min clearance m |",
        "|---|---|---|---|---|---|---|",
    ]
    for method in rows:
        m, p = report.methods[method], dataclasses.asdict(registry.method(method).paper)
        clearance = "-" if m.min_clearance_m is None else f"{m.min_clearance_m:.2f}"
        lines.append(
            f"| {method} | {_fmt_rate(m, 'success_rate')} ({100 * p['success_rate']:.0f}) "
            f"| {_fmt_rate(m, 'goal_rate')} ({100 * p['goal_rate']:.0f}) "
            f"| {_fmt_rate(m, 'avoidance_rate')} ({100 * p['avoidance_rate']:.0f}) "
            f"| {_fmt_len(m)} ({p['path_length_m']:.2f}) "
            f"| {_fmt_len(m, 'path_length_successful_m')} | {clearance} |"
        )
    return "\n".join(lines)


def _variant_table(reports: Mapping[str, Evaluation]) -> str:
    lines = ["| method | " + " | ".join(f"{t} success %" for t in reports) + " |",
             "|---|" + "---|" * len(reports)]
    for method in registry.PAPER_METHODS:
        cells = [_fmt_rate(r.methods[method], "success_rate") for r in reports.values()]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


Episodes = Mapping[str, Sequence[EpisodeResult]]
"""Each method's per-episode results, by method."""


def _comparisons(episodes: Episodes) -> dict[str, tuple[int, int, float]]:
    """Per other method: (solved by the ensemble alone, by the method alone, exact McNemar p)."""
    ours = [r.success for r in episodes["ensemble"]]
    return {method: mcnemar_exact(ours, [r.success for r in episodes[method]])
            for method in registry.PAPER_METHODS if method != "ensemble"}


def _reading(report: Evaluation, episodes: Episodes) -> list[str]:
    """Where the paper's method stands: the best planner or not, and behind whom."""
    methods = report.methods
    best = max(registry.PAPER_METHODS, key=lambda m: methods[m].success_rate)
    behind = [m for m, (ours, theirs, p) in _comparisons(episodes).items()
              if p < 0.05 and theirs > ours]
    ahead = [m for m, (ours, theirs, p) in _comparisons(episodes).items()
             if p < 0.05 and ours > theirs]
    ensemble = methods["ensemble"]
    path = ("no goal reached" if ensemble.path_length_m is None
            else f"mean path {ensemble.path_length_m:.2f} m")
    lo, hi = ensemble.success_rate_ci
    line = (f"**Reading.** The ensemble (the paper's method) succeeds in "
            f"{100 * ensemble.success_rate:.1f}% of the episodes (95% interval "
            f"{100 * lo:.1f}-{100 * hi:.1f}%), {path}; the most "
            f"successful method is {best} ({100 * methods[best].success_rate:.1f}%). ")
    if behind:
        line += f"The ensemble is significantly below {', '.join(behind)}"
    else:
        line += "No method is significantly above the ensemble"
    line += (f", and significantly above {', '.join(ahead)}." if ahead
             else ", and significantly above none.")
    return [line, ""]


def _findings(report: Evaluation, episodes: Episodes) -> list[str]:
    """The ensemble against each method on the same episodes: exact McNemar tests."""
    lines = []
    for method, (only_ours, only_theirs, p) in _comparisons(episodes).items():
        if p >= 0.05:
            verdict = "no significant difference"
        elif only_ours > only_theirs:
            verdict = "the ensemble is significantly better"
        else:
            verdict = f"{method} is significantly better"
        lines.append(
            f"- {method}: {100 * report.methods[method].success_rate:.1f}% vs the "
            f"ensemble's {100 * report.methods['ensemble'].success_rate:.1f}%; of the "
            f"episodes only one of them solved, the ensemble alone solved {only_ours} and "
            f"{method} alone {only_theirs} (exact McNemar p = {p:.2g}): {verdict}."
        )
    return lines


@dataclasses.dataclass(frozen=True)
class ReportPieces:
    """What a reproduction made, as the report reads it."""

    reports: dict[str, Evaluation]
    """The evaluation report of every task, by task."""
    episodes: Episodes
    """The main task's per-episode results (``episodes_path_planning.json``)."""
    walls: dict[str, tuple[float, bool]]
    """Each piece's wall time (s) and whether it was reused (`Pieces.walls`)."""
    figures: Mapping[str, Path]
    """The trajectory figures, by table (``table3``, ``table4``)."""
    replay_paths: Sequence[Path]
    """The HTML replays."""
    policies: Path
    """The policies evaluated."""
    out: Path
    """The run's directory."""
    seeds_record: SeedsRecord | None = None
    """The training run's per-seed record (`records.SEEDS_FILE`), if there is one."""
    leads: Sequence[tuple[SeedsRecord, str]] = ()
    """The (record, figure) of each profile the report leads with."""


def report_markdown(config, made: ReportPieces) -> str:
    """The reproduction report as Markdown, from the finished pieces."""
    lines = [
        *_title(config),
        *(line for record, figure in made.leads for line in profile_lead(record, figure)),
        *_results(config, made.reports, made.episodes),
        *(across_seeds_section(made.seeds_record, config.train) if made.seeds_record else []),
        *_trajectories(made.figures),
        *_readings(),
        *_provenance(config, made.walls, made.replay_paths, made.policies, made.out),
    ]
    return "\n".join(lines)


def _title(config) -> list[str]:
    return ["# Reproduction report: multi-objective RL path planning for a USV, with physics",
            "", f"Command: `{config.command or 'usv-mujoco reproduce'}`  ",
            f"Profile: `{config.profile}` (every reading of either profile: the readings table "
            f"below)", ""]


def _readings() -> list[str]:
    return ["## The readings of the paper", "",
            "Every setting the paper prints, needs a reading for, or leaves out, and what each "
            "profile does (generated from the code: `readings.readings_table`). `paper` follows "
            "the paper's printed conditions where it is explicit, except the two printed "
            "settings the table marks as switches that no shipped policy was trained with.",
            "", readings_table(), ""]


def _results(config, reports, episodes) -> list[str]:
    main = reports[MAIN_TASK]
    variants = [task for task in reports if task != MAIN_TASK]
    return [
        f"## The shipped policies on the evaluation scenes (profile `{config.profile}`)", "",
        f"Evaluation seed {config.seed}; episode i of every method uses the same scene. "
        f"{main.episodes} episodes on path_planning, "
        f"{reports[variants[0]].episodes} on each variant; collisions do not end episodes.",
        "",
        "Rates with Wilson 95% intervals in brackets; the paper's figures (100 episodes, a "
        "kinematic boat) in parentheses. Path length, mean ± std, two ways: over the episodes "
        "that reach the goal, a collision on the way included (\"goal reached\", compared "
        "with the paper's figure), and over the successful episodes only (\"successful\": "
        "goal reached without a collision, the more natural reading of the paper's Table 3).",
        "",
        *_reading(main, episodes),
        "### Table 3: ensemble methods",
        "",
        _table(main, registry.paper_table(3)),
        "",
        "### Table 4: path-planning methods",
        "",
        _table(main, registry.paper_table(4)),
        "",
        "### Ensemble against each method (path_planning)",
        "",
        *_findings(main, episodes),
        "",
        "### Beyond the paper: ocean current, noisy sensing, wind and waves",
        "",
        _variant_table({t: reports[t] for t in variants}),
        "",
        "`path_planning_current`: a uniform current of up to 0.3 m/s drawn per episode; "
        "`path_planning_noisy`: obstacle positions observed with 0.2 m noise through a "
        "Kalman tracker; `path_planning_wind`: a 5 m/s beam wind with NORSOK gusts; "
        "`path_planning_waves`: beam waves of WMO sea state 2 (JONSWAP, Hs 0.15 m); "
        "`path_planning_storm`: a 7 m/s wind and waves of sea state 3 (Hs 0.375 m). The "
        "policies were trained in calm water without any of them.",
        "",
    ]


def _trajectories(figures) -> list[str]:
    return [
        "### Trajectories",
        "",
        f"![Table 3 methods]({figures['table3'].name})",
        "",
        f"![Table 4 methods]({figures['table4'].name})",
        "",
        "The ensemble's path is coloured by the sub-agent it follows: CA (obstacle avoidance, "
        "blue) or TA (goal approaching, purple). Red: obstacle tracks, final positions solid.",
        "",
    ]


def _retrained(policies: Path) -> list[str]:
    """A paragraph naming each policy whose own validation success differs from the one its
    selection record gives its seed: it was retrained after the run that selected it, so that
    run's across-seed and switching figures are not its own."""
    differ = []
    for manifest_path in sorted(policies.glob("*/manifest.json")):
        m = read_json(manifest_path)
        recorded = m.get("selection", {}).get("validation_success", {}).get(str(m.get("seed")))
        if "validation_success" in m and recorded is not None and \
                recorded != m["validation_success"]:
            differ.append(f"{m['method']} seed {m['seed']} ({m['validation_success']}; the "
                          f"run's {recorded})")
    if not differ:
        return []
    return [f"Retrained after the run that selected them, so the across-seed figures and the "
            f"switching record above are that run's, not theirs (greedy validation success): "
            f"{', '.join(differ)}.", ""]


def _provenance(config, walls, replay_paths, policies, out) -> list[str]:
    """Learning curves, replays, the policies' manifests, wall times and versions."""
    lines = []
    if (out / "learning_curves.png").exists():
        source = "this run" if config.train else "the shipped policies' training runs"
        lines += ["## Learning curves", "",
                  f"Rolling training success (exploring) and greedy validation success on "
                  f"held-out scenes, from {source}; each policy is its best-validated network.",
                  "", "![learning curves](learning_curves.png)", ""]
    lines += ["## HTML replays", ""]
    lines += [f"- [{p.stem}]({p.relative_to(out)})" for p in replay_paths]
    lines += ["", "## Policies", "",
              "| policy | training episodes | seed | greedy validation success | "
              "training wall time s | command |", "|---|---|---|---|---|---|"]
    for manifest_path in sorted(policies.glob("*/manifest.json")):
        m = read_json(manifest_path)
        lines.append(
            f"| {manifest_path.parent.name} | {m.get('episodes')} | {m.get('seed')} | "
            f"{m.get('validation_success')} | {m.get('wall_time_s')} | "
            f"`{m.get('training_command')}` |"
        )
    lines += ["", *_retrained(policies)]
    lines += ["## Run", "", "| piece | wall time s | reused |", "|---|---|---|"]
    lines += [f"| {name} | {wall:.1f} | {'yes' if reused else 'no'} |"
              for name, (wall, reused) in walls.items()]
    lines += ["", "Versions: " + ", ".join(f"{k} {v}" for k, v in _versions().items()), ""]
    return lines
