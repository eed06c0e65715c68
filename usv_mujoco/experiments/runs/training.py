"""Training a method of the registry, one or several training seeds together, keeping the best
policy of each.

The seeds of one method train as one group (`train_method`, over
`agents.training.train_group` and its episode engine; one seed is a group of one): their
environments are one batch, their networks one batched computation (`agents.group.DQNGroup`),
and each seed's directory is a complete single run (checkpoint, metrics.csv, policy/). DQN's
greedy performance wanders during training, so every budget/16 episodes each seed's greedy
network is snapshotted and validated on `VALIDATION_EPISODES` held-out scenes
(`rollout.validation_seed`, never the evaluation scenes); snapshots are validated as soon as
there is one per seed, all of them in one batch of episodes, and the best-validated network is
the seed's policy, written to ``<run>/policy`` with a manifest of its provenance (an
ensemble's pins the digests of the sub-agents it was trained with). Each seed's checkpoint
holds its record (best policy, snapshots not yet validated), so a resumed group ships the
policies of the checkpoints' own histories (`_ValidationKeeper`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shlex
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usv_mujoco import __version__
from usv_mujoco.experiments.methods import loaders, registry
from usv_mujoco.experiments.runs.rollout import (
    check_seed,
    make_batch,
    reseed_env_random,
    run_episodes,
    validation_seed,
)
from usv_mujoco.io import atomic_write_text, copy_tree, locked_directory, read_json
from usv_mujoco.suite.views import VIEW_NAME, scene_view
from usv_mujoco.vessel.params import VesselParams

VALIDATION_EPISODES = 100
"""Greedy validation episodes per check; the best-validated network becomes the policy. With
50, picking the best of 16 checks was optimistic by several points (an obstacle sub-agent
validated at 1.0 scored 97.5% on 200 held-out scenes)."""
VALIDATION_ENVS = 128
"""At most this many validation episodes of one network are stepped together."""


@dataclasses.dataclass(frozen=True)
class SeedRun:
    """One training seed of a group and where it lives."""

    seed: int
    """Its run seed: weights, exploration, replay and its training scenes."""
    out_dir: Path
    """Its run directory (checkpoint, metrics.csv, policy/)."""
    policies_dir: Path | None = None
    """Where a method with sub-agents finds this seed's (None: the shipped policies)."""


@dataclasses.dataclass(frozen=True)
class TrainingSetup:
    """How a method's seeds are trained: everything but the seeds and their places."""

    episodes: int | None = None
    """Training episodes per seed (None: the method's budget under the profile; an override is
    scaled as a profile's lever scales the budget, `_budget`)."""
    resume: bool = False
    """Continue each seed from its checkpoint, if it has one."""
    progress: bool = True
    """Show a progress bar."""
    checkpoint_every: int = 25
    """Checkpoint a seed every this many of its episodes (0: at the end and on interrupt)."""
    validate_every: int | None = None
    """Validate every this many episodes (None: a sixteenth of the budget)."""
    command: str | None = None
    """The command line recorded in the manifests (None: this process's)."""
    task_kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """Suite task arguments (e.g. ``vessel`` for a sweep point)."""
    validation_episodes: int | None = None
    """Greedy episodes per validation (None: `VALIDATION_EPISODES`)."""
    profile: registry.Profile = registry.PROFILES["default"]
    """The profile it is trained under (a named one, or an ablation's variant; in the
    manifest)."""


def episode_info(flags) -> dict[str, Any]:
    """Per-episode metrics from the task's flags (``success`` drives the training curve)."""
    flags = flags.as_dict()
    return {
        "success": int(flags["success"]),
        "goal_reached": int(flags["goal_reached"]),
        "collided": int(flags["collided"]),
        "path_length_m": round(flags["path_length_m"], 4),
    }


class _Validator:
    """Validates snapshots of several seeds' networks in one batch of greedy episodes."""

    def __init__(self, learner: Any, entry: registry.Method, runs: Sequence[SeedRun],
                 episodes: int, sub_agents: Sequence[Sequence[Any]] | None,
                 task_kwargs: Mapping[str, Any]) -> None:
        self.learner, self.entry, self.runs, self.episodes = learner, entry, runs, episodes
        self.sub_agents = sub_agents
        self.batch = make_batch(entry.training.task,
                                len(runs) * min(episodes, VALIDATION_ENVS),
                                **{**task_kwargs, "terminate_on_collision": False,
                                   "profile": entry.readings})

    def __call__(self, snapshots: Sequence[tuple[int, dict[str, Any]]]) -> list[float]:
        """Greedy validation success of each (member, weights) on that member's scenes."""
        from agents.ensemble import StackedEnsemble
        from agents.group import StackedGreedy, stack_weights

        group = self.learner
        main = stack_weights([weights for _, weights in snapshots], group.obs_dim,
                             group.n_actions, group.config)
        view = scene_view(self.entry.scene, self.entry.readings)
        if self.sub_agents is None:
            policy = StackedGreedy(main, view)
        else:
            subs, sub_views = _stacked_sub_agents([self.sub_agents[m] for m, _ in snapshots])
            policy = StackedEnsemble(subs, sub_views, view, self.entry.sees_proposals, main,
                                     self.entry.min_control_steps)
        seeds, owners = [], []
        for slot, (member, _) in enumerate(snapshots):
            seeds += [validation_seed(self.runs[member].seed, i) for i in range(self.episodes)]
            owners += [slot] * self.episodes
        played = run_episodes(self.batch, policy, seeds, owners=owners)
        return [sum(p.flags.success for p in played[s * self.episodes:(s + 1) * self.episodes])
                / self.episodes for s in range(len(snapshots))]


class _ValidationKeeper:
    """Each seed's per-episode metrics, validation snapshots and best-validated policy.

    Member k's record (episodes seen; snapshots not validated yet; the best network's weights
    and manifest) is its checkpoint's extra state, so a resumed seed continues from the record
    of its checkpoint's episodes, whatever a kill left in its ``policy/``; restoring it
    rewrites that directory from it. Snapshots are validated oldest first, as soon as there are
    as many as seeds (at the end, all of them): a snapshot's score depends on its weights and
    its seed only, so when it is validated changes nothing.
    """

    def __init__(self, learner: Any, validate: _Validator, every: int, total: int,
                 manifests: Sequence[loaders.Manifest], runs: Sequence[SeedRun]) -> None:
        self.learner, self.validate, self.every, self.total = learner, validate, every, total
        self.manifests, self.runs = manifests, runs
        self.records: list[dict[str, Any]] = [{"episode": 0, "best": None, "pending": []}
                                              for _ in runs]

    def state_dict(self, member: int) -> dict[str, Any]:
        return self.records[member]

    def load_state_dict(self, member: int, state: dict[str, Any]) -> None:
        self.records[member] = {"episode": int(state["episode"]), "best": state["best"],
                                "pending": list(state["pending"])}
        if state["best"] is None:  # no validation yet: any policy there is from a lost run
            shutil.rmtree(self._policy_dir(member), ignore_errors=True)
        else:
            self._write(member, state["best"])

    def episode_end(self, member: int, envs) -> dict[str, Any]:
        from agents.saved_policy import policy_manifest

        info = episode_info(envs.flags(member))
        record = self.records[member]
        episode = record["episode"] + 1
        pending = record["pending"]
        if episode % self.every == 0 or episode == self.total:
            snapshot = {"episode": episode,
                        "weights": self.learner.online.state_dict(member),
                        "manifest": policy_manifest(self.learner.members[member],
                                                    self.manifests[member])}
            pending = [*pending, snapshot]
        self.records[member] = {**record, "episode": episode, "pending": pending}  # at once
        return info

    def late_columns(self, final: bool) -> list[tuple[int, int, dict[str, Any]]]:
        # (episode, member) is unique, so the sort never compares the snapshots themselves.
        waiting = sorted((snap["episode"], member, snap)
                         for member, record in enumerate(self.records)
                         for snap in record["pending"])
        columns: list[tuple[int, int, dict[str, Any]]] = []
        while len(waiting) >= len(self.runs) or (final and waiting):
            chosen, waiting = waiting[:len(self.runs)], waiting[len(self.runs):]
            snaps = [(member, snap) for _, member, snap in chosen]
            scores = self.validate([(member, snap["weights"]) for member, snap in snaps])
            for (member, snap), score in zip(snaps, scores, strict=True):
                self._keep(member, snap, score)
                columns.append((member, snap["episode"] - 1, {"validation_success": score}))
        return columns

    def _keep(self, member: int, snap: dict[str, Any], score: float) -> None:
        """Record a validated snapshot: the member's best if it beats the best so far."""
        record = self.records[member]
        best = record["best"]
        if best is None or score > best["manifest"]["validation_success"]:
            best = {"weights": snap["weights"], "manifest": {
                **snap["manifest"], "validation_success": score,
                "validation_episode": snap["episode"],
                "validation_episodes": self.validate.episodes,
            }}
            self._write(member, best)
        pending = [s for s in record["pending"] if s is not snap]
        self.records[member] = {**record, "best": best, "pending": pending}  # never half

    def _policy_dir(self, member: int) -> Path:
        return self.runs[member].out_dir / "policy"

    def _write(self, member: int, best: dict[str, Any]) -> None:
        from agents.saved_policy import write_policy

        write_policy(self._policy_dir(member), best["weights"], best["manifest"])


def _manifest(entry: registry.Method, episodes: int, seed: int, command: str,
              sub_digests: dict[str, str], vessel: VesselParams,
              profile: registry.Profile) -> loaders.Manifest:
    manifest = {
        "method": entry.name,
        "task": entry.training.task,
        loaders.VESSEL: vessel.identity(),
        loaders.PROFILE: profile.record(),
        "observation_keys": list(entry.observation_keys),
        "observation_view": VIEW_NAME,
        "training_command": command,
        "seed": seed,
        "episodes": episodes,
        "package_version": __version__,
    }
    if entry.uses:
        manifest["sub_agents"] = dict(zip(entry.choice_names, entry.uses, strict=True))
        manifest[loaders.SUB_AGENT_DIGESTS] = sub_digests
        manifest[loaders.SEES_PROPOSALS] = entry.sees_proposals
    return manifest


def _stacked_sub_agents(per_member: Sequence[Sequence[Any]]):
    """Each sub-agent stacked over the members (network k is member k's) and their views."""
    from agents.networks import StackedQNetworks

    n_subs = len(per_member[0])
    stacks = [StackedQNetworks([subs[j][0].network for subs in per_member])
              for j in range(n_subs)]
    return stacks, [view for _, view in per_member[0]]


def _check_setup(setup: TrainingSetup, episodes: int, runs: Sequence[SeedRun]) -> int:
    """The validation episodes, once every count and seed of the run is checked."""
    from agents.training import check_counts

    n_validation = (VALIDATION_EPISODES if setup.validation_episodes is None
                    else setup.validation_episodes)
    check_counts(episodes=(episodes, 1), validation_episodes=(n_validation, 1),
                 checkpoint_every=(setup.checkpoint_every, 0))
    if not runs:
        raise ValueError("give at least one training seed")
    for run in runs:
        check_seed(run.seed)
    seeds = [run.seed for run in runs]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"training seeds must be distinct, got {seeds}")
    return n_validation


def train_method(method: str, runs: Sequence[SeedRun],
                setup: TrainingSetup = TrainingSetup()) -> list[loaders.Manifest]:
    """Train ``method`` once per seed of ``runs``, all together; each seed's best-validated
    policy lands in its ``out_dir/policy``. Returns each seed's manifest.

    A method that uses sub-agents loads each seed's from its ``policies_dir``. Every input is
    checked before a directory is created; the run holds each directory's lock
    (`locked_directory`).
    """
    import torch

    from agents.group import DQNGroup, ViewActor
    from agents.training import Member, Schedule, train_group

    entry = registry.method(registry.check_methods([method], registry.TRAINABLE)[0],
                            setup.profile)
    episodes = _budget(entry, setup.episodes)
    n_validation = _check_setup(setup, episodes, runs)
    torch.set_num_threads(1)
    command = setup.command or shlex.join(sys.argv)
    vessel = setup.task_kwargs.get("vessel") or VesselParams.preset()
    envs = make_batch(entry.training.task, len(runs),
                      **{**setup.task_kwargs, "profile": entry.readings})
    view = scene_view(entry.scene, entry.readings)
    obs_dim, courses = view.size(envs.observation_spec()), int(envs.action_spec().num_values)
    configs = [dataclasses.replace(entry.training.config, seed=run.seed) for run in runs]
    subs, digests = None, [{} for _ in runs]
    actor: Any = ViewActor(view)
    if entry.uses:
        subs, digests = _load_sub_agents(entry, runs, vessel, setup.profile)
        from agents.ensemble import StackedEnsemble, proposal_size

        actor = StackedEnsemble(*_stacked_sub_agents(subs), view, entry.sees_proposals,
                                min_control_steps=entry.min_control_steps)
        obs_dim += proposal_size(len(entry.uses), courses, entry.sees_proposals)
    learner = DQNGroup(obs_dim, len(entry.uses) or courses, configs)
    manifests = [_manifest(entry, episodes, run.seed, command, digests[i], vessel, setup.profile)
                 for i, run in enumerate(runs)]
    keeper = _ValidationKeeper(
        learner, _Validator(learner, entry, runs, n_validation, subs, setup.task_kwargs),
        setup.validate_every or max(1, episodes // 16), episodes, manifests, runs)
    schedule = Schedule(episodes, setup.checkpoint_every, setup.resume, setup.progress)
    start = time.perf_counter()
    with contextlib.ExitStack() as locks:
        for run in runs:
            locks.enter_context(locked_directory(run.out_dir, subdirs=("policy",)))
        rows = train_group(envs, learner, [Member(r.seed, Path(r.out_dir)) for r in runs],
                             schedule, actor, keeper, seed_env=_reseed_member)
        return [_finish_manifest(Path(run.out_dir), member_rows, command, start)
                for run, member_rows in zip(runs, rows, strict=True)]


def _budget(entry: registry.Method, override: int | None) -> int:
    """Training episodes of ``entry`` (a method under a profile): its budget, or ``override``
    scaled by that budget's ratio to the registry's own (a lever that doubles the sub-agents'
    budget doubles an override too)."""
    if override is None:
        return entry.training.episodes
    ratio = entry.training.episodes / registry.METHODS[entry.name].training.episodes
    return max(1, round(override * ratio))


def _reseed_member(envs, member: int, seed: int) -> None:
    """Reseed environment ``member`` of the batch (its next episode's scene) from ``seed``."""
    reseed_env_random(envs.random[member], seed)


def _load_sub_agents(entry: registry.Method, runs: Sequence[SeedRun], vessel: VesselParams,
                     profile: registry.Profile):
    """Each seed's sub-agents (Q-function, view), trained under ``profile``'s switches that bear
    on them, and their weights' digests."""
    from agents.saved_policy import DIGEST

    subs, digests = [], []
    for run in runs:
        context = registry.load_context(run.policies_dir, run.seed, vessel, vessel, profile)
        q_functions, views = loaders.sub_agents(entry, context)
        subs.append(list(zip(q_functions, views, strict=True)))
        digests.append({name: q.manifest[DIGEST]
                        for name, q in zip(entry.uses, q_functions, strict=True)})
    return subs, digests


def _finish_manifest(out_dir: Path, rows, command: str, start: float) -> loaders.Manifest:
    """Add the run's totals to the best policy's manifest; returns the manifest."""
    recent = rows[-100:]
    final = read_json(out_dir / "policy" / "manifest.json")
    final.update({
        "episodes": len(rows),
        "training_command": command,
        "wall_time_s": round(float(rows[-1]["wall_time_s"]), 1),
        "session_wall_time_s": round(time.perf_counter() - start, 1),
        "final_training_success": round(float(np.mean([r["success"] for r in recent])), 4),
        "final_training_success_window": len(recent),
    })
    atomic_write_text(out_dir / "policy" / "manifest.json",
                      json.dumps(final, indent=2, sort_keys=True) + "\n")
    return final


def train_into(method: str, runs: Sequence[SeedRun],
               setup: TrainingSetup = TrainingSetup()) -> list[loaders.Manifest]:
    """`train_method`, then install each seed's policy into its ``policies_dir``.

    The policies a method uses are read from the same ``policies_dir``, so training a
    method's dependencies first into the same directories trains a whole stack per seed.
    """
    manifests = train_method(method, runs, setup)
    for run in runs:
        target = Path(run.policies_dir) / method
        shutil.rmtree(target, ignore_errors=True)
        copy_tree(Path(run.out_dir) / "policy", target)
    return manifests
