"""The reproduction report: Markdown tables beside the paper's, paired tests, figures, runs."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from usv_mujoco.experiments.methods import registry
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


def _fmt_rate(metrics: dict[str, Any], name: str) -> str:
    lo, hi = metrics[f"{name}_ci"]
    return f"{100 * metrics[name]:.1f} [{100 * lo:.0f}, {100 * hi:.0f}]"


def _fmt_len(metrics: dict[str, Any], key: str = "path_length_m") -> str:
    if metrics.get(key) is None:
        return "-"
    std = metrics[f"{key}_std"]
    return f"{metrics[key]:.2f}" + ("" if std is None else f" ± {std:.2f}")


def _table(report: dict[str, Any], rows: tuple[str, ...]) -> str:
    lines = [
        "| method | path planning % (paper) | goal % (paper) | no collision % (paper) "
        "| path m, goal reached (paper) | path m, successful | min clearance m |",
        "|---|---|---|---|---|---|---|",
    ]
    for method in rows:
        m, p = report["methods"][method], dataclasses.asdict(registry.method(method).paper)
        clearance = "-" if m["min_clearance_m"] is None else f"{m['min_clearance_m']:.2f}"
        lines.append(
            f"| {method} | {_fmt_rate(m, 'success_rate')} ({100 * p['success_rate']:.0f}) "
            f"| {_fmt_rate(m, 'goal_rate')} ({100 * p['goal_rate']:.0f}) "
            f"| {_fmt_rate(m, 'avoidance_rate')} ({100 * p['avoidance_rate']:.0f}) "
            f"| {_fmt_len(m)} ({p['path_length_m']:.2f}) "
            f"| {_fmt_len(m, 'path_length_successful_m')} | {clearance} |"
        )
    return "\n".join(lines)


def _variant_table(reports: dict[str, dict[str, Any]]) -> str:
    lines = ["| method | " + " | ".join(f"{t} success %" for t in reports) + " |",
             "|---|" + "---|" * len(reports)]
    for method in registry.PAPER_METHODS:
        cells = [_fmt_rate(r["methods"][method], "success_rate") for r in reports.values()]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _comparisons(episodes: dict[str, list[dict[str, Any]]]) -> dict[str, tuple[int, int, float]]:
    """Per other method: (solved by the ensemble alone, by the method alone, exact McNemar p)."""
    ours = [r["success"] for r in episodes["ensemble"]]
    return {method: mcnemar_exact(ours, [r["success"] for r in episodes[method]])
            for method in registry.PAPER_METHODS if method != "ensemble"}


def _reading(report: dict[str, Any], episodes: dict[str, list[dict[str, Any]]]) -> list[str]:
    """Where the paper's method stands: the best planner or not, and behind whom."""
    methods = report["methods"]
    best = max(registry.PAPER_METHODS, key=lambda m: methods[m]["success_rate"])
    behind = [m for m, (ours, theirs, p) in _comparisons(episodes).items()
              if p < 0.05 and theirs > ours]
    ahead = [m for m, (ours, theirs, p) in _comparisons(episodes).items()
             if p < 0.05 and ours > theirs]
    ensemble = methods["ensemble"]
    path = ("no goal reached" if ensemble["path_length_m"] is None
            else f"mean path {ensemble['path_length_m']:.2f} m")
    lo, hi = ensemble["success_rate_ci"]
    line = (f"**Reading.** The ensemble (the paper's method) succeeds in "
            f"{100 * ensemble['success_rate']:.1f}% of the episodes (95% interval "
            f"{100 * lo:.1f}-{100 * hi:.1f}%), {path}; the most "
            f"successful method is {best} ({100 * methods[best]['success_rate']:.1f}%). ")
    if behind:
        line += f"The ensemble is significantly below {', '.join(behind)}"
    else:
        line += "No method is significantly above the ensemble"
    line += (f", and significantly above {', '.join(ahead)}." if ahead
             else ", and significantly above none.")
    return [line, ""]


def _findings(report: dict[str, Any], episodes: dict[str, list[dict[str, Any]]]) -> list[str]:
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
            f"- {method}: {100 * report['methods'][method]['success_rate']:.1f}% vs the "
            f"ensemble's {100 * report['methods']['ensemble']['success_rate']:.1f}%; of the "
            f"episodes only one of them solved, the ensemble alone solved {only_ours} and "
            f"{method} alone {only_theirs} (exact McNemar p = {p:.2g}): {verdict}."
        )
    return lines


@dataclasses.dataclass(frozen=True)
class ReportPieces:
    """What a reproduction made, as the report reads it."""

    reports: dict[str, dict[str, Any]]
    """The evaluation report of every task, by task."""
    episodes: dict[str, Any]
    """The main task's per-episode results (``episodes_path_planning.json``)."""
    walls: dict[str, tuple[float, bool]]
    """Each piece's wall time (s) and whether it was reused (`Pieces.walls`)."""
    figures: Any
    """The trajectory figures."""
    replay_paths: Any
    """The HTML replays."""
    policies: Path
    """The policies evaluated."""
    out: Path
    """The run's directory."""
    seeds_record: dict[str, Any] | None = None
    """The training run's per-seed record (`reproduce.SEEDS_FILE`), if there is one."""
    leads: Sequence[tuple[dict[str, Any], str]] = ()
    """The (record, figure) of each profile the report leads with."""


def report_markdown(config, made: ReportPieces) -> str:
    """The reproduction report as Markdown, from the finished pieces."""
    lines = [
        *_title(config),
        *(line for record, figure in made.leads for line in _profile_lead(record, figure)),
        *_results(config, made.reports, made.episodes),
        *(_across_seeds(made.seeds_record, config.train) if made.seeds_record else []),
        *_trajectories(made.figures),
        *_provenance(config, made.walls, made.replay_paths, made.policies, made.out),
    ]
    return "\n".join(lines)


def _title(config) -> list[str]:
    return ["# Reproduction report: multi-objective RL path planning for a USV, with physics",
            "", f"Command: `{config.command or 'usv-mujoco reproduce'}`  ",
            f"Profile: `{config.profile}` (the README's table of profiles)", ""]


_VERDICTS = {"better": "significantly better than", "equal": "not significantly different from",
             "worse": "significantly worse than"}
"""The ensemble against a baseline, by the seed-paired test at 5%."""


def _verdict(p: float, difference: float) -> str:
    """A key of `_VERDICTS`."""
    if p >= 0.05:
        return "equal"
    return "better" if difference > 0 else "worse"


TARGET_SUCCESS = 0.97
TARGET_PATH_M = 16.5
"""The target for the default profile's ensemble (issue 21): mean success over seeds >= 97%,
not significantly below any baseline (seed-paired), mean successful path <= 16.5 m."""


def _target(record: dict[str, Any], below: list[str]) -> list[str]:
    """Whether the default profile's ensemble reaches `TARGET_SUCCESS` and `TARGET_PATH_M`
    without being significantly below any baseline."""
    success = record["across_seeds"]["ensemble"]["mean"]
    paths = [record["per_seed"][str(s)]["ensemble"]["path_length_successful_m"]
             for s in record["training_seeds"]]
    paths = [p for p in paths if p is not None]
    path = sum(paths) / len(paths) if paths else math.inf
    reached = success >= TARGET_SUCCESS and path <= TARGET_PATH_M and not below
    missed = [f"success {100 * success:.1f}%" if success < TARGET_SUCCESS else "",
              f"path {path:.2f} m" if path > TARGET_PATH_M else "",
              f"significantly below {', '.join(below)}" if below else ""]
    return ["", f"**Target** (ensemble >= {100 * TARGET_SUCCESS:.0f}% over seeds, not "
            f"significantly below any baseline, successful path <= {TARGET_PATH_M} m): "
            + ("reached." if reached else
               "not reached (" + "; ".join(m for m in missed if m) + ").")]


def _profile_lead(record: dict[str, Any], figure: str) -> list[str]:
    """Is the ensemble's advantage real under this record's profile: each method's mean over
    seeds with its interval, the seed- and scene-paired tests, the trade-off figure and what
    each switch did."""
    name, seeds = record["profile"]["name"], record["training_seeds"]
    evaluation = record["evaluation"]
    lines = [
        f"## Profile `{name}`: the ensemble against each baseline over {len(seeds)} training "
        "seeds", "",
        f"Success on the {evaluation['episodes']} evaluation scenes of {evaluation['task']} "
        f"(evaluation seed {evaluation['seed']}): per method the mean over the training seeds "
        f"{seeds[0]}-{seeds[-1]}, a 95% bootstrap interval of that mean, the spread, and the "
        "mean path of successful episodes.", "",
        "| method | mean success % | 95% interval % | std | range % | path m, successful |",
        "|---|---|---|---|---|---|",
    ]
    for method, row in record["across_seeds"].items():
        lo, hi = row["ci95"] or (math.nan, math.nan)
        paths = [record["per_seed"][str(s)][method]["path_length_successful_m"] for s in seeds]
        paths = [p for p in paths if p is not None]
        path = f"{sum(paths) / len(paths):.2f}" if paths else "-"
        std = "-" if row["std"] is None else f"{100 * row['std']:.1f}"
        lines.append(f"| {method} | {100 * row['mean']:.1f} | [{100 * lo:.1f}, {100 * hi:.1f}] "
                     f"| {std} | {100 * row['min']:.1f}-{100 * row['max']:.1f} | {path} |")
    lines += ["", "The ensemble against each baseline: seed-paired (exact sign-flip test of the "
                  "per-seed differences; it asks whether the training method is better) and "
                  "scene-paired (exact McNemar over every (seed, scene) pair; it asks whether "
                  "these trained policies are), verdict by the seed-paired test at 5%:", "",
              "| baseline | mean difference, points | seed-paired p | scene-paired: ensemble "
              "only / baseline only, p | verdict |", "|---|---|---|---|---|"]
    verdicts: dict[str, list[str]] = {}
    for method, test in record.get("ensemble_against", {}).items():
        scene = test["scene_paired"]
        verdict = _verdict(test["seed_paired_p"], test["mean_difference"])
        verdicts.setdefault(verdict, []).append(method)
        lines.append(
            f"| {method} | {100 * test['mean_difference']:+.1f} | {test['seed_paired_p']:.3g} "
            f"| {scene['ensemble_only']} / {scene[f'{method}_only']}, {scene['p']:.2g} "
            f"| ensemble {_VERDICTS[verdict]} {method} |")
    if verdicts:
        lines += ["", f"**Answer (profile `{name}`).** Across training seeds the ensemble is "
                  + "; ".join(f"{text} {', '.join(verdicts[key])}"
                              for key, text in _VERDICTS.items() if key in verdicts) + "."]
        lines += _target(record, verdicts.get("worse", [])) if name == "default" else []
    lines += ["", f"![success against path length, one point per seed]({figure})", "",
              "Each point is one training seed of a method (crosses: the means): success "
              "against the mean path of its successful episodes.", ""]
    return [*lines, *_ablations(record.get("ablations", {}), name),
            *_levers(record.get("levers_chosen", {}), record.get("chosen_levers_against", {}),
                     name), ""]


def _results(config, reports, episodes) -> list[str]:
    main = reports[MAIN_TASK]
    variants = [task for task in reports if task != MAIN_TASK]
    return [
        f"## The shipped policies on the evaluation scenes (profile `{config.profile}`)", "",
        f"Evaluation seed {config.seed}; episode i of every method uses the same scene. "
        f"{main['episodes']} episodes on path_planning, "
        f"{reports[variants[0]]['episodes']} on each variant; collisions do not end episodes.",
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
        "### Beyond the paper: ocean current and noisy sensing",
        "",
        _variant_table({t: reports[t] for t in variants}),
        "",
        "`path_planning_current`: a uniform current of up to 0.3 m/s drawn per episode; "
        "`path_planning_noisy`: obstacle positions observed with 0.2 m noise through a "
        "Kalman tracker. The policies were trained without either.",
        "",
    ]


def _across_seeds(record: dict[str, Any], this_run: bool) -> list[str]:
    """Each trained method's success over the training seeds, and the seed it ships."""
    summary, selection = record["across_seeds"], record["selection"]
    evaluation = record["evaluation"]
    source = "this run" if this_run else "the training run of the shipped policies"
    seeds = record["training_seeds"]
    lines = [
        "## Across training seeds", "",
        f"Each trained method was trained with {len(seeds)} seeds ({source}); success on the "
        f"{evaluation['episodes']} evaluation scenes of {evaluation['task']} (evaluation seed "
        f"{evaluation['seed']}) per training seed, their mean ± standard deviation and a 95% "
        "bootstrap interval across seeds. The shipped policy of each method is its seed with "
        "the best greedy validation success (validation scenes, never these).", "",
        "| method | " + " | ".join(f"seed {s} %" for s in seeds)
        + " | mean ± std % | 95% interval % | shipped seed |",
        "|---|" + "---|" * (len(seeds) + 3),
    ]
    for method, row in summary.items():
        cells = [f"{100 * row['by_seed'][str(s)]:.1f}" for s in seeds]
        std = "" if row["std"] is None else f" ± {100 * row['std']:.1f}"
        lo, hi = row["ci95"] or (None, None)
        ci = "-" if lo is None else f"[{100 * lo:.1f}, {100 * hi:.1f}]"
        shipped = _shipped_seed(method, selection)
        lines.append(f"| {method} | " + " | ".join(cells)
                     + f" | {100 * row['mean']:.1f}{std} | {ci} | {shipped} |")
    return [*lines, "", *_switching(record.get("switching")), ""]


def _ablations(rows: dict[str, Any], profile: str) -> list[str]:
    """What each switch did to the ensemble, on the same evaluation scenes and seeds."""
    if len(rows) < 2:
        return []
    lines = [f"### What each reading does to the ensemble (from the `{profile}` profile)", "",
             "Each variant sets one switch to the other profile's value, or one lever (rows "
             "marked *lever*) to a value tried, and retrains what it bears on (the sub-agent, "
             "then the ensemble) with every training seed and the same budget (a sub-agent "
             "budget lever: that budget); evaluated on the same scenes. Mean ± std over seeds; "
             "the change against the profile's own ensemble with its seed-paired sign-flip p; "
             "the mean greedy validation success (validation scenes: what a lever is chosen "
             "by).", "",
             "| ensemble | success % | change, points (p) | validation % | goal % "
             "| no collision % | path m, successful |", "|---|---|---|---|---|---|---|"]
    base_name = f"ensemble ({profile} profile)"
    base = rows[base_name]
    for name, row in [(base_name, base), *((n, r) for n, r in rows.items() if r is not base)]:
        cells = []
        for metric, scale in (("success_rate", 100), ("goal_rate", 100),
                              ("avoidance_rate", 100), ("path_length_successful_m", 1)):
            value = row[metric]
            digits = 1 if scale == 100 else 2
            std = "" if value["std"] is None else f" ± {scale * value['std']:.{digits}f}"
            cells.append("—" if value["mean"] is None
                         else f"{scale * value['mean']:.{digits}f}{std}")
        change = "—" if row is base else (
            f"{100 * (row['success_rate']['mean'] - base['success_rate']['mean']):+.1f} "
            f"({row['seed_paired_p_vs_base']:.2g})")
        validation = row.get("validation_success", {}).get("mean")
        validation = "—" if validation is None else f"{100 * validation:.1f}"
        label = f"{name} (*lever*)" if row.get("lever") else name
        lines.append(f"| {label} | {cells[0]} | {change} | {validation} | "
                     + " | ".join(cells[1:]) + " |")
    return lines


def _levers(chosen: dict[str, Any], against: dict[str, Any], profile: str) -> list[str]:
    """Which value of each lever validation chose (the evaluation scenes choose nothing), and
    each chosen variant's ensemble against the baselines over the seeds."""
    if not chosen:
        return []
    picks = ", ".join(f"`{lever}={value}`" for lever, value in chosen.items())
    lines = [f"Levers chosen by mean validation success (profile `{profile}`, the default "
             f"value on a tie): {picks}. The shipped policies keep the profile's own levers; a "
             "chosen value other than the default is the candidate for the next profile."]
    budget = chosen.get("sub_agent_episodes")
    if budget is not None:
        stack = [registry.METHODS[m].training.episodes for m in (*registry.SUB_AGENTS,
                                                                   "ensemble")]
        single = registry.METHODS["per_ddqn"].training.episodes
        lines.append(f"At the paper's budgets, a sub-agent budget of {budget} episodes gives "
                     f"the ensemble's stack "
                     f"{2 * budget + stack[-1]} training episodes against the single-policy "
                     f"baselines' {single} (the paper's {' + '.join(map(str, stack))} = "
                     f"{sum(stack)}), and validates every {budget // 16} episodes instead of "
                     f"{stack[0] // 16}: not a like-for-like comparison with the baselines.")
    for name, tests in against.items():
        lines.append(f"Against the baselines across seeds, `{name}`'s ensemble is "
                     + "; ".join(f"{_VERDICTS[_verdict(t['seed_paired_p'], t['mean_difference'])]}"
                                 f" {method} ({100 * t['mean_difference']:+.1f} points, "
                                 f"p = {t['seed_paired_p']:.2g})"
                                 for method, t in tests.items()) + ".")
    return ["", " ".join(lines), ""]


def _switching(switching: dict[str, Any] | None) -> list[str]:
    """Which sub-agent was in control when the shipped ensemble's collisions began."""
    if not switching:
        return []
    by_agent = switching["collisions_by_agent_in_control"]
    share = switching["share_of_steps_by_agent"]
    return [f"Switching (the shipped ensemble, {switching['episodes']} evaluation "
            f"scenes): collisions began with "
            + ", ".join(f"{name} in control in {n}" for name, n in by_agent.items())
            + f" episodes, {switching['collisions_within_2_steps_of_a_switch']} of them "
              f"within two steps of a switch; "
            + ", ".join(f"{name} controls {100 * v:.0f}% of the steps"
                        for name, v in share.items()) + "."]


def _shipped_seed(method: str, selection: dict[str, Any]) -> str:
    """The seed each method ships (its own, or for voting rules its sub-agents')."""
    if method in selection:
        return str(selection[method]["seed"])
    used = registry.method(method).uses
    return ", ".join(f"{name} {selection[name]['seed']}" for name in used) if used else "-"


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
    lines += ["", "## Run", "", "| piece | wall time s | reused |", "|---|---|---|"]
    lines += [f"| {name} | {wall:.1f} | {'yes' if reused else 'no'} |"
              for name, (wall, reused) in walls.items()]
    lines += ["", "Versions: " + ", ".join(f"{k} {v}" for k, v in _versions().items()), ""]
    return lines
