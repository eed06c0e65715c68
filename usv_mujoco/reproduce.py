"""The main job: reproduce the paper's Tables 3 and 4 with physics and write a report.

``usv-mujoco reproduce --out DIR`` evaluates every method with the shipped policies (or, with
``--train``, trains everything from scratch first) on ``path_planning`` and the
beyond-the-paper variants, draws trajectories of the same scenes for every method, writes HTML
replays, and puts it all in ``DIR/report.md``. Each piece is recorded in ``DIR/pieces.json``
with the settings that produced it; rerunning with the same ``--out`` reuses finished pieces.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.metadata
import json
import platform
import shlex
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents.checkpoint import atomic_write_text
from usv_mujoco import evaluation, methods
from usv_mujoco.evaluation import evaluation_seed
from usv_mujoco.report import write_json

TABLE3 = ("rank_voting", "linear_voting", "ensemble")
"""The paper's Table 3: ensemble methods."""
TABLE4 = ("astar_orca", "dueling_dqn", "per_ddqn", "ensemble")
"""The paper's Table 4: other path-planning methods."""
ALL_METHODS = ("ensemble", "linear_voting", "rank_voting", "per_ddqn", "dueling_dqn",
               "astar_orca")
VARIANTS = ("path_planning_current", "path_planning_noisy")
TRAIN_ORDER = ("obstacle_avoidance", "goal_approaching", "ensemble", "per_ddqn", "dueling_dqn")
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
    train_episodes: int | None = None
    """Override every method's training budget (default: the paper's)."""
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


class _Pieces:
    """Finished pieces of a run, keyed by name, with the settings that made them."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.done: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}

    def run(self, name: str, settings: dict[str, Any], outputs: list[Path],
            make: Callable[[], Any]) -> tuple[Any, float, bool]:
        """(result, wall seconds, reused) of piece ``name``; reruns it if anything changed."""
        entry = self.done.get(name)
        if entry and entry["settings"] == settings and all(p.exists() for p in outputs):
            return entry.get("result"), entry["wall_s"], True
        start = time.perf_counter()
        result = make()
        wall = time.perf_counter() - start
        self.done[name] = {"settings": settings, "wall_s": wall, "result": result}
        atomic_write_text(self.path, json.dumps(self.done, indent=2, sort_keys=True))
        return result, wall, False


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("usv-mujoco", "mujoco", "dm-control", "torch", "numpy", "meshcat", "filterpy"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _policy_fingerprint(policies: Path) -> dict[str, Any]:
    """What identifies the policies a piece used: their manifests' seeds and episodes."""
    out = {}
    for manifest in sorted(policies.glob("*/manifest.json")):
        data = json.loads(manifest.read_text())
        out[manifest.parent.name] = [data.get("seed"), data.get("episodes"),
                                     data.get("validation_success")]
    return out


def run(config: ReproduceConfig) -> Path:
    """Run every piece (reusing finished ones) and write ``report.md``; returns its path."""
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    pieces = _Pieces(out / "pieces.json")
    walls: dict[str, tuple[float, bool]] = {}

    policies = methods.default_policies_dir()
    if config.train:
        policies = out / "policies"
        for method in TRAIN_ORDER:
            run_dir = out / "training" / method

            def make(method=method, run_dir=run_dir) -> dict[str, Any]:
                manifest = methods.train_method(
                    method, run_dir, episodes=config.train_episodes, seed=config.seed,
                    resume=True, policies_dir=policies, progress=config.progress,
                    command=config.command, validation_episodes=config.validation_episodes,
                )
                shutil.rmtree(policies / method, ignore_errors=True)
                shutil.copytree(run_dir / "policy", policies / method)
                return {k: manifest[k] for k in ("episodes", "validation_success",
                                                  "final_training_success", "wall_time_s")}

            settings = {"episodes": config.train_episodes, "seed": config.seed}
            _, wall, reused = pieces.run(f"train/{method}", settings,
                                         [policies / method / "manifest.json"], make)
            walls[f"train {method}"] = (wall, reused)
    fingerprint = _policy_fingerprint(policies)
    curves = {}
    for method in TRAIN_ORDER:  # trained here, or the shipped policies' own training records
        metrics = (out / "training" / method if config.train else policies / method)
        if (metrics / "metrics.csv").exists():
            curves[method] = list(csv.DictReader((metrics / "metrics.csv").open()))
    if curves:
        from usv_mujoco.plots import learning_curves_figure

        learning_curves_figure(curves, out / "learning_curves.png")

    reports: dict[str, dict[str, Any]] = {}
    for task, episodes in (("path_planning", config.episodes),
                           *((v, min(config.variant_episodes, config.episodes))
                             for v in VARIANTS)):
        path = out / f"evaluation_{task}.json"
        per_episode = out / f"episodes_{task}.json"

        def make(task=task, episodes=episodes, path=path, per_episode=per_episode) -> None:
            report, results = evaluation.evaluate(
                ALL_METHODS, episodes=episodes, seed=config.seed, task=task,
                workers=config.workers, policies_dir=policies, progress=config.progress,
            )
            write_json(path, report)
            write_json(per_episode, {
                method: [dataclasses.asdict(r) for r in rows] for method, rows in results.items()
            })

        settings = {"episodes": episodes, "seed": config.seed, "policies": fingerprint}
        _, wall, reused = pieces.run(f"evaluate/{task}", settings, [path, per_episode], make)
        walls[f"evaluate {task} ({episodes} episodes x {len(ALL_METHODS)} methods)"] = (
            wall, reused)
        reports[task] = json.loads(path.read_text())

    figures = {"table3": out / "trajectories_table3.png",
               "table4": out / "trajectories_table4.png"}

    def make_figures() -> None:
        from usv_mujoco.plots import trajectory_figure
        from usv_mujoco.render import record_episode

        recordings = {}
        for method in ALL_METHODS:
            env = methods.make_env("path_planning", 0, terminate_on_collision=False)
            policy = methods.load_method(method, policies, seed=config.seed)
            recordings[method] = [
                record_episode(env, policy, evaluation_seed(config.seed, i), method=method)
                for i in range(TRAJECTORY_SCENES)
            ]
        trajectory_figure({m: recordings[m] for m in TABLE3}, figures["table3"],
                          "Ensemble methods on the same three scenes (cf. the paper's Fig. 12)")
        trajectory_figure({m: recordings[m] for m in TABLE4}, figures["table4"],
                          "Path-planning methods on the same scenes (cf. the paper's Fig. 13)")

    settings = {"seed": config.seed, "policies": fingerprint, "scenes": TRAJECTORY_SCENES}
    _, wall, reused = pieces.run("figures", settings, list(figures.values()), make_figures)
    walls["trajectory figures"] = (wall, reused)

    replay_paths = [out / "replays" / f"{m}_episode{i}.html"
                    for m in ALL_METHODS for i in range(config.replays)]

    def make_replays() -> None:
        from usv_mujoco.render import replay_to_html

        (out / "replays").mkdir(exist_ok=True)
        for method in ALL_METHODS:
            for i in range(config.replays):
                replay_to_html(method, "path_planning", evaluation_seed(config.seed, i),
                               out / "replays" / f"{method}_episode{i}.html", policies)

    settings = {"seed": config.seed, "policies": fingerprint, "replays": config.replays}
    _, wall, reused = pieces.run("replays", settings, replay_paths, make_replays)
    walls["HTML replays"] = (wall, reused)

    report_path = out / "report.md"
    atomic_write_text(report_path, _report_markdown(config, reports, walls, figures,
                                                    replay_paths, policies, out))
    return report_path


def _fmt_rate(metrics: dict[str, Any], name: str) -> str:
    lo, hi = metrics[f"{name}_ci"]
    return f"{100 * metrics[name]:.1f} [{100 * lo:.0f}, {100 * hi:.0f}]"


def _fmt_len(metrics: dict[str, Any]) -> str:
    if metrics["path_length_m"] is None:
        return "-"
    std = metrics["path_length_m_std"]
    return f"{metrics['path_length_m']:.2f}" + ("" if std is None else f" ± {std:.2f}")


def _table(report: dict[str, Any], rows: tuple[str, ...]) -> str:
    paper = evaluation.PAPER_RESULTS
    lines = [
        "| method | path planning % (paper) | goal % (paper) | no collision % (paper) "
        "| path m (paper) | min clearance m |",
        "|---|---|---|---|---|---|",
    ]
    for method in rows:
        m, p = report["methods"][method], paper[method]
        clearance = "-" if m["min_clearance_m"] is None else f"{m['min_clearance_m']:.2f}"
        lines.append(
            f"| {method} | {_fmt_rate(m, 'success_rate')} ({100 * p['success_rate']:.0f}) "
            f"| {_fmt_rate(m, 'goal_rate')} ({100 * p['goal_rate']:.0f}) "
            f"| {_fmt_rate(m, 'avoidance_rate')} ({100 * p['avoidance_rate']:.0f}) "
            f"| {_fmt_len(m)} ({p['path_length_m']:.2f}) | {clearance} |"
        )
    return "\n".join(lines)


def _variant_table(reports: dict[str, dict[str, Any]]) -> str:
    lines = ["| method | " + " | ".join(f"{t} success %" for t in reports) + " |",
             "|---|" + "---|" * len(reports)]
    for method in ALL_METHODS:
        cells = [_fmt_rate(r["methods"][method], "success_rate") for r in reports.values()]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _findings(report: dict[str, Any], episodes: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The ensemble against each method on the same episodes: exact McNemar tests."""
    ours = [r["success"] for r in episodes["ensemble"]]
    lines = []
    for method in ALL_METHODS[1:]:
        theirs = [r["success"] for r in episodes[method]]
        only_ours, only_theirs, p = evaluation.mcnemar_exact(ours, theirs)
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


def _report_markdown(config, reports, walls, figures, replay_paths, policies, out) -> str:
    main = reports["path_planning"]
    manifests = {
        p.parent.name: json.loads(p.read_text()) for p in sorted(policies.glob("*/manifest.json"))
    }
    lines = [
        "# Reproduction report: multi-objective RL path planning for a USV, with physics",
        "",
        f"Command: `{config.command or 'usv-mujoco reproduce'}`  ",
        f"Evaluation seed {config.seed}; episode i of every method uses the same scene. "
        f"{main['episodes']} episodes on path_planning, "
        f"{reports[VARIANTS[0]]['episodes']} on each variant; collisions do not end episodes.",
        "",
        "Rates with Wilson 95% intervals in brackets; the paper's figures (100 episodes, a "
        "kinematic boat) in parentheses. Path length: mean ± std over goal-reaching episodes.",
        "",
        "## Table 3: ensemble methods",
        "",
        _table(main, TABLE3),
        "",
        "## Table 4: path-planning methods",
        "",
        _table(main, TABLE4),
        "",
        "## Ensemble against each method (path_planning)",
        "",
        *_findings(main, json.loads((out / "episodes_path_planning.json").read_text())),
        "",
        "## Beyond the paper: ocean current and noisy sensing",
        "",
        _variant_table({t: reports[t] for t in VARIANTS}),
        "",
        "`path_planning_current`: a uniform current of up to 0.3 m/s drawn per episode; "
        "`path_planning_noisy`: obstacle positions observed with 0.2 m noise through a "
        "Kalman tracker. The policies were trained without either.",
        "",
        "## Trajectories",
        "",
        f"![Table 3 methods]({figures['table3'].name})",
        "",
        f"![Table 4 methods]({figures['table4'].name})",
        "",
        "The ensemble's path is coloured by the sub-agent it follows: CA (obstacle avoidance, "
        "blue) or TA (goal approaching, purple). Red: obstacle tracks, final positions solid.",
        "",
    ]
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
    for name, m in manifests.items():
        lines.append(
            f"| {name} | {m.get('episodes')} | {m.get('seed')} | "
            f"{m.get('validation_success')} | {m.get('wall_time_s')} | "
            f"`{m.get('training_command')}` |"
        )
    lines += ["", "## Run", "", "| piece | wall time s | reused |", "|---|---|---|"]
    lines += [f"| {name} | {wall:.1f} | {'yes' if reused else 'no'} |"
              for name, (wall, reused) in walls.items()]
    lines += ["", "Versions: " + ", ".join(f"{k} {v}" for k, v in _versions().items()), ""]
    return "\n".join(lines)


def command_line(argv: list[str]) -> str:
    """The command as typed, for the report."""
    return shlex.join(["usv-mujoco", *argv])
