"""The report's sections over training seeds: each profile's lead (the ensemble against each
baseline, the target), the across-seed table with the seed each method ships, what each
switch or lever did to the ensemble, and the shipped ensemble's switching."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.switches import Setting
from usv_mujoco.experiments.paper.records import REFERENCE, AblationRow, SeedsRecord, Switching
from usv_mujoco.experiments.runs.records import Comparison, Selection
from usv_mujoco.experiments.statistics import leave_one_seed_out, scene_clustered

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


def _target(record: SeedsRecord, below: list[str]) -> list[str]:
    """Whether the default profile's ensemble reaches `TARGET_SUCCESS` and `TARGET_PATH_M`
    without being significantly below any baseline."""
    success = record.across_seeds["ensemble"].mean
    path = _mean_path(record, "ensemble")
    path = math.inf if path is None else path
    reached = success >= TARGET_SUCCESS and path <= TARGET_PATH_M and not below
    missed = [f"success {100 * success:.1f}%" if success < TARGET_SUCCESS else "",
              f"path {path:.2f} m" if path > TARGET_PATH_M else "",
              f"significantly below {', '.join(below)}" if below else ""]
    return ["", f"**Target** (ensemble >= {100 * TARGET_SUCCESS:.0f}% over seeds, not "
            f"significantly below any baseline, successful path <= {TARGET_PATH_M} m): "
            + ("reached." if reached else
               "not reached (" + "; ".join(m for m in missed if m) + ").")]


def _mean_path(record: SeedsRecord, method: str) -> float | None:
    """The mean over the training seeds of ``method``'s mean successful path (None where no
    seed has one)."""
    paths = [record.per_seed[str(s)][method].path_length_successful_m
             for s in record.training_seeds]
    paths = [p for p in paths if p is not None]
    return sum(paths) / len(paths) if paths else None


def _success_by_seed(record: SeedsRecord, method: str) -> dict[str, float]:
    return {str(s): record.per_seed[str(s)][method].success_rate for s in record.training_seeds}


def _outcome_table(record: SeedsRecord, method: str, without: str | None = None) -> np.ndarray:
    """``method``'s per-scene outcomes, a row per training seed (but ``without``)."""
    return np.asarray([[int(c) for c in record.outcomes[str(s)][method]]
                       for s in record.training_seeds if str(s) != without])


def spread_line(record: SeedsRecord) -> str:
    """Which method's success spreads most over the seeds, and where the ensemble ranks."""
    stds = sorted(((row.std, method) for method, row in record.across_seeds.items()
                   if row.std is not None), reverse=True)
    if len(stds) < 2:
        return ""
    rank = [method for _, method in stds].index(REFERENCE) + 1 if any(
        m == REFERENCE for _, m in stds) else None
    line = (f"Spread over the seeds (standard deviation of success): widest {stds[0][1]} "
            f"({100 * stds[0][0]:.1f} points), narrowest {stds[-1][1]} "
            f"({100 * stds[-1][0]:.1f})")
    if rank is not None:
        line += (f"; the ensemble's {100 * stds[rank - 1][0]:.1f} is the "
                 f"{_ORDINALS[rank - 1]} widest of {len(stds)}")
    return line + "."


_ORDINALS = ("1st", "2nd", "3rd", "4th", "5th", "6th", "7th", "8th", "9th")


def leave_one_out_line(record: SeedsRecord, method: str) -> str:
    """The ensemble against ``method`` once without each seed: the range of the seed-paired
    difference, and each seed without which a verdict (seed-paired, or scene-paired where the
    record keeps the outcomes) changes."""
    test = record.ensemble_against[method]
    left = leave_one_seed_out(_success_by_seed(record, REFERENCE),
                              _success_by_seed(record, method))
    low, high = min(left, key=lambda x: x.mean_difference), max(left,
                                                                key=lambda x: x.mean_difference)
    verdict = _verdict(test.seed_paired_p, test.mean_difference)
    flips = [x.seed for x in left if _verdict(x.seed_paired_p, x.mean_difference) != verdict]
    line = (f"Without one seed, {method}: the difference runs from "
            f"{100 * low.mean_difference:+.1f} (without seed {low.seed}) to "
            f"{100 * high.mean_difference:+.1f} points (without seed {high.seed}); the "
            f"seed-paired verdict ({_VERDICTS[verdict]}) "
            + (f"changes without seed {', '.join(flips)}" if flips else "holds without any one")
            + " (7 seeds: p >= 2/128)")
    if test.scene_paired is not None:
        scene = test.scene_paired.clustered
        verdict = _verdict(scene.p, scene.mean_difference)
        changed = []
        for seed in map(str, record.training_seeds):
            other = scene_clustered(_outcome_table(record, REFERENCE, seed),
                                    _outcome_table(record, method, seed))
            if _verdict(other.p, other.mean_difference) != verdict:
                changed.append(f"seed {seed} ({100 * other.mean_difference:+.1f} points, "
                               f"p = {other.p:.2g})")
        line += ("; the scene-paired verdict on these policies "
                 + (f"changes without {', '.join(changed)}" if changed else
                    "holds without any one"))
    return line + "."


def profile_lead(record: SeedsRecord, figure: str) -> list[str]:
    """Is the ensemble's advantage real under this record's profile: each method's mean over
    seeds with its interval, the seed- and scene-paired tests, each without one seed, the
    trade-off figure and what each switch did."""
    name, seeds = record.profile.name, record.training_seeds
    evaluation = record.evaluation
    lines = [
        f"## Profile `{name}`: the ensemble against each baseline over {len(seeds)} training "
        "seeds", "",
        f"Success on the {evaluation.episodes} evaluation scenes of {evaluation.task} "
        f"(evaluation seed {evaluation.seed}): per method the mean over the training seeds "
        f"{seeds[0]}-{seeds[-1]}, a 95% t interval of that mean, the spread, and the "
        "mean path of successful episodes.", "",
        "| method | mean success % | 95% interval % | std | range % | path m, successful |",
        "|---|---|---|---|---|---|",
    ]
    for method, row in record.across_seeds.items():
        lo, hi = row.ci95 or (math.nan, math.nan)
        path = _mean_path(record, method)
        path = "-" if path is None else f"{path:.2f}"
        std = "-" if row.std is None else f"{100 * row.std:.1f}"
        lines.append(f"| {method} | {100 * row.mean:.1f} | [{100 * lo:.1f}, {100 * hi:.1f}] "
                     f"| {std} | {100 * row.min:.1f}-{100 * row.max:.1f} | {path} |")
    lines += ["", spread_line(record)]
    lines += ["", "The ensemble against each baseline. Seed-paired: the exact sign-flip test of "
                  "the per-seed differences (is the training method better, on these scenes?). "
                  "Scene-paired, every seed on the same scenes: with the seeds as given and "
                  "each scene's outcomes over the seeds one draw (are these trained policies "
                  "better?), and with seeds and scenes both drawn at random (two-way; is the "
                  "training method better, on any scenes?), t tests over the seeds x scenes "
                  "table (`statistics`). Verdict by the seed-paired test at 5%:", "",
              "| baseline | mean difference, points | seed-paired p | scene-paired, these "
              "policies: ensemble only / baseline only, p | two-way, seeds and scenes: 95% "
              "interval, p | verdict |", "|---|---|---|---|---|---|"]
    verdicts: dict[str, list[str]] = {}
    for method, test in record.ensemble_against.items():
        verdict = _verdict(test.seed_paired_p, test.mean_difference)
        verdicts.setdefault(verdict, []).append(method)
        scene, crossed = "not in this record", "not in this record"
        if test.scene_paired is not None:
            paired = test.scene_paired
            scene = f"{paired.reference_only} / {paired.method_only}, {paired.clustered.p:.2g}"
            lo, hi = paired.crossed.ci95
            crossed = f"[{100 * lo:+.1f}, {100 * hi:+.1f}], {paired.crossed.p:.2g}"
        lines.append(
            f"| {method} | {100 * test.mean_difference:+.1f} | {test.seed_paired_p:.3g} "
            f"| {scene} | {crossed} | ensemble {_VERDICTS[verdict]} {method} |")
    if len(seeds) >= 3:  # a seed left out leaves two or more
        lines += ["", *(f"- {leave_one_out_line(record, method)}"
                        for method in record.ensemble_against)]
    if verdicts:
        lines += ["", f"**Answer (profile `{name}`).** Across training seeds the ensemble is "
                  + "; ".join(f"{text} {', '.join(verdicts[key])}"
                              for key, text in _VERDICTS.items() if key in verdicts) + "."]
        lines += _target(record, verdicts.get("worse", [])) if name == "default" else []
    lines += ["", f"![success against path length, one point per seed]({figure})", "",
              "Each point is one training seed of a method (crosses: the means): success "
              "against the mean path of its successful episodes.", ""]
    return [*lines, *_ablations(record.ablations, name),
            *_levers(record.levers_chosen, record.chosen_levers_against, name), ""]


def across_seeds_section(record: SeedsRecord, this_run: bool) -> list[str]:
    """Each trained method's success over the training seeds, and the seed it ships."""
    summary, selection = record.across_seeds, record.selection
    evaluation = record.evaluation
    source = "this run" if this_run else "the training run of the shipped policies"
    seeds = record.training_seeds
    lines = [
        "## Across training seeds", "",
        f"Each trained method was trained with {len(seeds)} seeds ({source}); success on the "
        f"{evaluation.episodes} evaluation scenes of {evaluation.task} (evaluation seed "
        f"{evaluation.seed}) per training seed, their mean ± standard deviation and a 95% "
        "t interval across seeds. The shipped policy of each method is its seed with "
        "the best greedy validation success (validation scenes, never these).", "",
        "| method | " + " | ".join(f"seed {s} %" for s in seeds)
        + " | mean ± std % | 95% interval % | shipped seed |",
        "|---|" + "---|" * (len(seeds) + 3),
    ]
    for method, row in summary.items():
        cells = [f"{100 * row.by_seed[str(s)]:.1f}" for s in seeds]
        std = "" if row.std is None else f" ± {100 * row.std:.1f}"
        ci = "-" if row.ci95 is None else f"[{100 * row.ci95[0]:.1f}, {100 * row.ci95[1]:.1f}]"
        shipped = _shipped_seed(method, selection)
        lines.append(f"| {method} | " + " | ".join(cells)
                     + f" | {100 * row.mean:.1f}{std} | {ci} | {shipped} |")
    return [*lines, "", *_switching(record.switching), ""]


def _ablations(rows: Mapping[str, AblationRow], profile: str) -> list[str]:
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
            value = getattr(row, metric)
            digits = 1 if scale == 100 else 2
            std = "" if value.std is None else f" ± {scale * value.std:.{digits}f}"
            cells.append("—" if value.mean is None else f"{scale * value.mean:.{digits}f}{std}")
        change = "—" if row is base or row.move is None else (
            f"{100 * (row.success_rate.mean - base.success_rate.mean):+.1f} "
            f"({row.move.seed_paired_p_vs_base:.2g})")
        validation = None if row.validation_success is None else row.validation_success.mean
        validation = "—" if validation is None else f"{100 * validation:.1f}"
        label = f"{name} (*lever*)" if row.move is not None and row.move.lever else name
        lines.append(f"| {label} | {cells[0]} | {change} | {validation} | "
                     + " | ".join(cells[1:]) + " |")
    return lines


def _levers(chosen: Mapping[str, Setting], against: Mapping[str, Mapping[str, Comparison]],
            profile: str) -> list[str]:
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
                     + "; ".join(f"{_VERDICTS[_verdict(t.seed_paired_p, t.mean_difference)]}"
                                 f" {method} ({100 * t.mean_difference:+.1f} points, "
                                 f"p = {t.seed_paired_p:.2g})"
                                 for method, t in tests.items()) + ".")
    return ["", " ".join(lines), ""]


def _switching(switching: Switching | None) -> list[str]:
    """Which sub-agent was in control when the shipped ensemble's collisions began."""
    if switching is None:
        return []
    by_agent = switching.collisions_by_agent_in_control
    share = switching.share_of_steps_by_agent
    return [f"Switching (the shipped ensemble, {switching.episodes} evaluation "
            f"scenes): collisions began with "
            + ", ".join(f"{name} in control in {n}" for name, n in by_agent.items())
            + f" episodes, {switching.collisions_within_2_steps_of_a_switch} of them "
              f"within two steps of a switch; "
            + ", ".join(f"{name} controls {100 * v:.0f}% of the steps"
                        for name, v in share.items()) + "."]


def _shipped_seed(method: str, selection: Mapping[str, Selection]) -> str:
    """The seed each method ships (its own, or for voting rules its sub-agents')."""
    if method in selection:
        return str(selection[method].seed)
    used = registry.method(method).uses
    return ", ".join(f"{name} {selection[name].seed}" for name in used) if used else "-"
