"""The README's and the manual's results, written from the shipped records (`docs/generate.py`).

Every figure in them comes from a file shipped beside the policies in ``assets/policies``:
the two profiles' training records (``seeds.json``, ``seeds_paper.json``: each seed's
evaluation, the tests, the ablations, the selection) and the A* + ORCA planner's evaluation
(`PLANNER_FILES`, made by ``usv-mujoco evaluate --methods astar_orca --episodes 1000 --json
FILE [--profile paper]``: it trains nothing, so no training record holds it). The shipped
policy of a trained method is its selected seed, so its row is that seed's evaluation in the
record. ``python docs/generate.py --check`` (and ``tests/test_docs.py``) fail when a page's
copy differs from what these functions write.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.experiments.paper.records import (
    REFERENCE,
    SHIPPED_RECORDS,
    AblationRow,
    SeedsRecord,
)
from usv_mujoco.experiments.paper.seeds_report import _target, spread_line
from usv_mujoco.experiments.runs.evaluation import straight_line_m
from usv_mujoco.experiments.runs.records import Evaluation, Metrics, Scenes, read_record
from usv_mujoco.experiments.statistics import leave_one_seed_out

REPLICATE_FILE = "seeds_replicate.json"
"""A second 8-seed run of the `default` profile (``usv-mujoco reproduce --out R --train
--training-seeds 8 --no-ablations``, on the project's machine): it keeps each seed's per-scene
outcomes, so its comparisons carry the scene-paired tests that the shipped records, made before
outcomes were kept, cannot."""
PLANNER_FILES = {"default": "evaluation_astar_orca.json",
                 "paper": "evaluation_astar_orca_paper.json"}
"""The A* + ORCA planner's evaluation on the records' evaluation scenes, by profile."""
LABELS = {"ensemble": "**ensemble**", "per_ddqn": "PER-DDQN", "dueling_dqn": "dueling DQN",
          "linear_voting": "linear voting", "rank_voting": "rank voting",
          "astar_orca": "A* + ORCA"}
"""How the tables name the methods."""


@dataclasses.dataclass(frozen=True)
class Shipped:
    """The shipped records the tables are written from."""

    records: dict[str, SeedsRecord]
    """Each profile's training record, by profile."""
    planner: dict[str, Evaluation]
    """The A* + ORCA planner's evaluation, by profile."""
    replicate: SeedsRecord
    """The `default` profile's second run (`REPLICATE_FILE`)."""


def shipped(policies: Path | None = None) -> Shipped:
    """The records shipped in ``policies`` (default: the package's); ValueError where the
    planner's evaluation is not on its profile's evaluation scenes."""
    policies = default_policies_dir() if policies is None else Path(policies)
    records = {p: read_record(policies / f, SeedsRecord.from_json)
               for p, f in SHIPPED_RECORDS.items()}
    planner = {p: read_record(policies / f, Evaluation.from_json)
               for p, f in PLANNER_FILES.items()}
    for profile, evaluation in planner.items():
        scenes = Scenes(evaluation.episodes, evaluation.seed, evaluation.task)
        if scenes != records[profile].evaluation or evaluation.profile.name != profile:
            raise ValueError(f"{PLANNER_FILES[profile]}: {scenes} under profile "
                             f"{evaluation.profile.name!r}, not the {profile} record's "
                             f"{records[profile].evaluation}")
    replicate = read_record(policies / REPLICATE_FILE, SeedsRecord.from_json)
    if replicate.evaluation != records["default"].evaluation:
        raise ValueError(f"{REPLICATE_FILE}: {replicate.evaluation}, not the default record's "
                         f"{records['default'].evaluation}")
    return Shipped(records, planner, replicate)


def _mean_path(record: SeedsRecord, method: str) -> float:
    paths = [record.per_seed[str(s)][method].path_length_successful_m
             for s in record.training_seeds]
    return sum(p for p in paths if p is not None) / sum(p is not None for p in paths)


def _comparison(record: SeedsRecord, method: str) -> str:
    """The ensemble against ``method``: the seed-paired difference and p, the range of the
    difference without one seed, and the scene-paired p of these policies (where kept)."""
    test = record.ensemble_against[method]
    left = leave_one_seed_out(*({str(s): record.per_seed[str(s)][m].success_rate
                                 for s in record.training_seeds} for m in (REFERENCE, method)))
    low, high = (f(x.mean_difference for x in left) for f in (min, max))
    cell = (f"{100 * test.mean_difference:+.1f} pts, p = {test.seed_paired_p:.2g} "
            f"(without one seed {100 * low:+.1f} to {100 * high:+.1f})")
    if test.scene_paired is not None:
        cell += f"; these policies, scene-paired p = {test.scene_paired.clustered.p:.2g}"
    return cell


def seeds_table(made: Shipped) -> str:
    """Each trained paper method over the training seeds under both profiles: mean success with
    its 95% t interval, the mean successful path, the ensemble against it."""
    default, paper = made.records["default"], made.records["paper"]
    head = " | ".join(f"`{p}` success % [95%] | path m | ensemble vs it, seed-paired"
                      for p in ("default", "paper"))
    lines = [f"| method | {head} |", "|---|" + "---|" * 6]
    for method in (REFERENCE, "per_ddqn", "dueling_dqn", "linear_voting", "rank_voting"):
        cells = []
        for record in (default, paper):
            row = record.across_seeds[method]
            lo, hi = row.ci95
            cells += [f"{100 * row.mean:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]",
                      f"{_mean_path(record, method):.2f}",
                      "" if method == REFERENCE else _comparison(record, method)]
        lines.append(f"| {LABELS[method]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _shipped_metrics(record: SeedsRecord, method: str) -> Metrics:
    """The shipped policy's evaluation: its selected seed's, in the record."""
    return record.per_seed[str(record.selection[method].seed)][method]


def shipped_table(made: Shipped, profile: str = "default") -> str:
    """The shipped policies of ``profile`` on the evaluation scenes, the paper's figures in
    brackets."""
    record = made.records[profile]
    lines = ["| method | success % (paper) | mean path m, goal reached (paper) "
             "| path m, successful |", "|---|---|---|---|"]
    for method in ("per_ddqn", "dueling_dqn", REFERENCE, "astar_orca", "linear_voting",
                   "rank_voting"):
        m = (made.planner[profile].methods[method] if method == "astar_orca"
             else _shipped_metrics(record, method))
        paper = registry.METHODS[method].paper
        lo, hi = m.success_rate_ci
        label = {REFERENCE: "**ensemble** (the paper's method)",
                 "dueling_dqn": "dueling double DQN" if record.profile.switches.get(
                     "dueling_double") else "dueling DQN"}.get(method, LABELS[method])
        lines.append(f"| {label} | {100 * m.success_rate:.1f} [{100 * lo:.1f}, "
                     f"{100 * hi:.1f}] ({100 * paper.success_rate:.0f}) | "
                     f"{m.path_length_m:.2f} ({paper.path_length_m:.2f}) | "
                     f"{m.path_length_successful_m:.2f} |")
    return "\n".join(lines)


def _variant(row: AblationRow, base: AblationRow) -> list[str]:
    change = 100 * (row.success_rate.mean - base.success_rate.mean)
    return [f"`{row.move.switch}={row.move.value}`", f"{100 * row.success_rate.mean:.1f}",
            f"{change:+.1f} ({row.move.seed_paired_p_vs_base:.2g})",
            f"{100 * row.validation_success.mean:.1f}"]


def _base(record: SeedsRecord) -> AblationRow:
    return record.ablations[f"{REFERENCE} ({record.profile.name} profile)"]


def _base_label(record: SeedsRecord) -> str:
    base = _base(record)
    return (f"from `{record.profile.name}` ({100 * base.success_rate.mean:.1f}, validation "
            f"{100 * base.validation_success.mean:.1f})")


def readings_effect_table(made: Shipped) -> str:
    """Each switch moved to the other profile's value, from either profile, side by side
    (success mean over seeds, change and seed-paired p, mean validation success), in order
    of the change from `paper`."""
    default, paper = made.records["default"], made.records["paper"]

    def switches(record: SeedsRecord) -> dict[str, AblationRow]:
        return {r.move.switch: r for r in record.ablations.values()
                if r.move is not None and not r.move.lever}

    ours, theirs = switches(default), switches(paper)
    order = sorted(theirs, key=lambda s: -theirs[s].success_rate.mean)
    lines = [f"| {_base_label(paper)} | success % | change (p) | validation % | "
             f"{_base_label(default)} | success % | change (p) | validation % |",
             "|---|" + "---|" * 7]
    for switch in order:
        lines.append("| " + " | ".join([*_variant(theirs[switch], _base(paper)),
                                        *_variant(ours[switch], _base(default))]) + " |")
    return "\n".join(lines)


def levers_table(made: Shipped) -> str:
    """Each lever value tried from the default profile (same columns, and the path)."""
    default = made.records["default"]
    lines = [f"| {_base_label(default)} | success % | change (p) | validation % "
             "| path m, successful |", "|---|---|---|---|---|"]
    for row in default.ablations.values():
        if row.move is not None and row.move.lever:
            lines.append("| " + " | ".join(_variant(row, _base(default)))
                         + f" | {row.path_length_successful_m.mean:.2f} |")
    return "\n".join(lines)


def findings(made: Shipped) -> str:
    """The results' figures that prose would otherwise copy: paths against the straight-line
    limit, the spread over seeds, the chosen levers against the baselines, the target."""
    default = made.records["default"]
    learned = ("per_ddqn", "dueling_dqn", REFERENCE)
    paths = {m: _mean_path(default, m) for m in learned}
    shortest = min(paths, key=paths.get)
    limit = straight_line_m(default.evaluation.episodes, default.evaluation.seed,
                            default.evaluation.task)
    lines = ["- Paths under `default` (mean over seeds of the successful episodes' mean): "
             + ", ".join(f"{LABELS[m]} {paths[m]:.2f} m" for m in learned)
             + f"; the shortest of the learned planners is {LABELS[shortest]}'s; the "
             f"straight-line limit of these scenes is {limit:.2f} m "
             "(`evaluation.straight_line_m`)."]
    lines += [f"- `{p}`: {spread_line(r)}" for p, r in made.records.items()]
    for name, tests in default.chosen_levers_against.items():
        lines.append(f"- `{name}` against the baselines across seeds: " + "; ".join(
            f"{LABELS[m]} {100 * t.mean_difference:+.1f} points (p = {t.seed_paired_p:.2g})"
            for m, t in tests.items()) + ".")
    below = [m for m, t in default.ensemble_against.items()
             if t.seed_paired_p < 0.05 and t.mean_difference < 0]
    lines.append("- " + _target(default, below)[1])
    return "\n".join(lines)



def _p(p: float) -> str:
    """A p-value as the tables print it (one below double precision's smallest as such)."""
    return f"{p:.2g}" if p > 0 else "< 1e-300"


def replicate_table(made: Shipped) -> str:
    """The `default` profile's two runs side by side: each method's mean success over the seeds
    with its 95% t interval, and for the replicate the ensemble against each method seed-paired
    (with the range without one seed), scene-paired (these policies: each scene's mean
    difference over the seeds one draw) and two-way over seeds and scenes (the training
    method)."""
    shipped_run, again = made.records["default"], made.replicate
    lines = ["| method | shipped run: success % [95%] | second run: success % [95%] | second run: "
             "ensemble vs it, seed-paired | these policies, scene-paired p | the training "
             "method, two-way over seeds and scenes: points [95%], p |",
             "|---|---|---|---|---|---|"]
    for method in (REFERENCE, "per_ddqn", "dueling_dqn", "linear_voting", "rank_voting"):
        cells = []
        for record in (shipped_run, again):
            row = record.across_seeds[method]
            cells.append(f"{100 * row.mean:.1f} [{100 * row.ci95[0]:.1f}, {100 * row.ci95[1]:.1f}]")
        test = again.ensemble_against.get(method)
        if test is None or test.scene_paired is None:
            cells += ["", "", ""]
        else:
            cells.append(_comparison(again, method).split(";")[0])
            crossed = test.scene_paired.crossed
            cells += [_p(test.scene_paired.clustered.p),
                      f"{100 * crossed.mean_difference:+.1f} [{100 * crossed.ci95[0]:+.1f}, "
                      f"{100 * crossed.ci95[1]:+.1f}], p = {crossed.p:.2g}"]
        lines.append(f"| {LABELS[method]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
