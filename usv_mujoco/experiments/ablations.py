"""What each change to the paper's method does to the ensemble, measured on the same scenes.

For every training seed, each `ABLATIONS` variant of the ensemble is trained (all seeds of a
variant together, `training.train_group`) on that seed's own sub-agents (the same ones the
shipped method of that seed uses) with the same budget, then evaluated on the main scene's
evaluation scenes like the methods. `switching` measures, for an ensemble, which sub-agent was
in control when a collision began and how many steps after the main agent's last switch. The
report tabulates both (`report.py`).
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usv_mujoco.experiments import evaluation, registry
from usv_mujoco.experiments.pieces import Pieces
from usv_mujoco.experiments.rollout import evaluation_seed, make_batch, run_episodes
from usv_mujoco.experiments.seeds import Job, policy_files, seed_policies
from usv_mujoco.experiments.statistics import seed_summary
from usv_mujoco.experiments.training import SeedRun, TrainingSetup, train_into
from usv_mujoco.io import copy_tree

ABLATIONS: dict[str, dict[str, Any]] = {
    "the paper's main agent (observes the state only)": {"sees_proposals": False},
}
"""Variants of the shipped ensemble, by description: the registry fields each one changes."""


def _policies(out: Path, name: str, seed: int) -> Path:
    return Path(out) / "ablations" / _slug(name) / str(seed) / "policies"


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")[:60]


def ablation_job(name: str, seeds: tuple[int, ...], out: str, episodes: int | None,
                 validation_episodes: int | None, command: str) -> dict[str, Any]:
    """Train the ensemble variant ``name`` for all ``seeds`` together, each on its seed's
    sub-agents (copied afresh: a rerun after the seed's sub-agents were retrained uses the new
    ones); each seed's summary, and the job's wall time."""
    runs = []
    for seed in seeds:
        policies = _policies(Path(out), name, seed)
        for used in registry.METHODS["ensemble"].uses:
            shutil.rmtree(policies / used, ignore_errors=True)
            copy_tree(seed_policies(Path(out), seed) / used, policies / used)
        runs.append(SeedRun(seed, Path(out) / "ablations" / _slug(name) / str(seed) / "training",
                            policies))
    manifests = train_into("ensemble", runs, TrainingSetup(
        episodes=episodes, resume=True, progress=False, command=command,
        validation_episodes=validation_episodes, variant=ABLATIONS[name]))
    return {"seeds": {str(m["seed"]): {k: m[k] for k in ("seed", "validation_success",
                                                         "wall_time_s")} for m in manifests},
            "wall_time_s": max(m["session_wall_time_s"] for m in manifests)}


def ablation_jobs(out: Path, seeds: Sequence[int], pieces: Pieces, *,
                  episodes: int | None = None, validation_episodes: int | None = None,
                  command: str = "") -> list[Job]:
    """The jobs that train every variant for all the seeds, one per variant (those not yet
    done); they need the seeds' sub-agents, so they run beside the main agents' wave."""
    settings = {"episodes": episodes, "validation_episodes": validation_episodes,
                "seeds": list(seeds)}
    jobs = []
    for name in ABLATIONS:
        piece, label = f"ablation/{_slug(name)}", f"ablation {_slug(name)} ({len(seeds)} seeds)"
        outputs = [path for seed in seeds
                   for path in policy_files(_policies(out, name, seed), "ensemble")]
        if not pieces.finished(piece, settings, outputs, label=label):
            jobs.append(Job(piece, settings, label, outputs, ablation_job,
                            (name, tuple(seeds), str(out), episodes, validation_episodes,
                             command)))
    return jobs


def evaluate_ablations(out: Path, seeds: Sequence[int], episodes: int, seed: int,
                       workers: int | None) -> dict[str, Any]:
    """Each variant's ensembles on the evaluation scenes: per seed, and mean and spread."""
    rows: dict[str, Any] = {}
    for name in ABLATIONS:
        per_seed = {}
        for training_seed in seeds:
            report, _ = evaluation.evaluate(
                ["ensemble"], episodes=episodes, seed=seed, workers=workers,
                policies_dir=_policies(out, name, training_seed))
            per_seed[str(training_seed)] = report["methods"]["ensemble"]
        rows[name] = summarise_seeds(per_seed)
    return rows


def summarise_seeds(per_seed: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """`statistics.seed_summary` over seeds of success, goal and collision rates and path."""
    out: dict[str, Any] = {"seeds": sorted(per_seed, key=int)}
    for metric in ("success_rate", "goal_rate", "avoidance_rate", "path_length_m"):
        out[metric] = seed_summary({s: m[metric] for s, m in per_seed.items()})
    return out


def switching(policies: Path, episodes: int, seed: int) -> dict[str, Any]:
    """For the ensemble in ``policies``, over the evaluation scenes: the share of steps each
    sub-agent controls, the collisions by the sub-agent in control when they began, and how
    many began within two steps of the main agent's last switch."""
    policy = registry.load_policy("ensemble", policies, seed=seed)
    names = registry.METHODS["ensemble"].choice_names
    batch = make_batch("path_planning", evaluation.NUM_ENVS, terminate_on_collision=False)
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
    return {
        "episodes": episodes,
        "collisions_by_agent_in_control": by_agent,
        "collisions_within_2_steps_of_a_switch": int(sum(s <= 2 for s in since)),
        "share_of_steps_by_agent": {name: float(np.mean(control == k))
                                    for k, name in enumerate(names)},
    }
