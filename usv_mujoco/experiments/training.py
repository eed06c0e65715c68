"""Training a method of the registry with `agents.training.train`, keeping the best policy.

DQN's greedy performance wanders during training, so every budget/16 episodes the greedy
policy is validated on `VALIDATION_EPISODES` held-out scenes (`rollout.validation_seed`,
never the evaluation scenes), played together in a batch of environments; the
best-validated network is the method's policy, written to ``out_dir/policy`` with a manifest
of its provenance (an ensemble's pins the digests of the sub-agents it was trained with). The
checkpoint holds the record of the best policy, so a resumed run ships the policy of the
checkpoint's own history (`_BestPolicyKeeper`).
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from usv_mujoco import __version__
from usv_mujoco.experiments import loaders, registry
from usv_mujoco.experiments.rollout import (
    check_seed,
    make_batch,
    make_env,
    reseed_env,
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
"""At most this many validation episodes are stepped together (one batch, one forward pass
of the greedy network per step for all of them)."""


def episode_info(env) -> dict[str, Any]:
    """Per-episode metrics from the task's flags (``success`` drives the training curve)."""
    flags = env.task.flags.as_dict()
    return {
        "success": int(flags["success"]),
        "goal_reached": int(flags["goal_reached"]),
        "collided": int(flags["collided"]),
        "path_length_m": round(flags["path_length_m"], 4),
    }


class _BestPolicyKeeper:
    """Per-episode metrics; every ``every`` episodes a greedy validation, keeping the best.

    Its record (episodes seen; the best network's weights and manifest) is the training run's
    ``extra_state``: it is checkpointed with the learner and the metrics, so a resumed run
    continues from the record of the checkpoint's episodes, whatever a kill left in ``out``;
    restoring it rewrites ``out`` (the policy directory) from it.
    """

    def __init__(self, policy, batch, seed: int, every: int, total: int, out: Path, learner,
                 manifest: dict[str, Any], validation_episodes: int) -> None:
        self.policy, self.batch, self.seed, self.every, self.out = policy, batch, seed, every, out
        self.total, self.learner, self.manifest = total, learner, manifest
        self.validation_episodes = validation_episodes
        self.record: dict[str, Any] = {"episode": 0, "best": None}

    def state_dict(self) -> dict[str, Any]:
        return self.record

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.record = {"episode": int(state["episode"]), "best": state["best"]}
        if self.record["best"] is None:  # no validation yet: any policy there is from a lost run
            shutil.rmtree(self.out, ignore_errors=True)
        else:
            self._write(self.record["best"])

    def _write(self, best: dict[str, Any]) -> None:
        from agents.policy import write_policy

        write_policy(self.out, best["weights"], best["manifest"])

    def validate(self) -> float:
        seeds = [validation_seed(self.seed, i) for i in range(self.validation_episodes)]
        played = run_episodes(self.batch, self.policy, seeds)
        return sum(flags.success for flags, _ in played) / self.validation_episodes

    def __call__(self, env) -> dict[str, Any]:
        from agents.policy import policy_manifest

        info = episode_info(env)
        episode, best = self.record["episode"] + 1, self.record["best"]
        if episode % self.every == 0 or episode == self.total:
            score = self.validate()
            info["validation_success"] = score
            if best is None or score > best["manifest"]["validation_success"]:
                weights = {k: v.clone() for k, v in self.learner.online.state_dict().items()}
                best = {"weights": weights, "manifest": policy_manifest(self.learner, {
                    **self.manifest, "validation_success": score, "validation_episode": episode,
                    "validation_episodes": self.validation_episodes,
                })}
                self._write(best)
        self.record = {"episode": episode, "best": best}  # one assignment: old or new, never half
        return info


def _manifest(entry: registry.Method, episodes: int, seed: int, command: str | None,
              sub_digests: dict[str, str], vessel: VesselParams) -> dict[str, Any]:
    manifest = {
        "method": entry.name,
        "task": entry.training.task,
        loaders.VESSEL: vessel.identity(),
        "observation_keys": list(scene_view(entry.scene).keys),
        "observation_view": VIEW_NAME,
        "training_command": command or shlex.join(sys.argv),
        "seed": seed,
        "episodes": episodes,
        "package_version": __version__,
    }
    if entry.uses:
        manifest["sub_agents"] = dict(zip(entry.choice_names, entry.uses, strict=True))
        manifest[loaders.SUB_AGENT_DIGESTS] = sub_digests
        manifest[loaders.SEES_PROPOSALS] = entry.sees_proposals
    return manifest


def _learner(entry: registry.Method, env, seed: int, policies_dir, vessel: VesselParams):
    """(learner, its greedy batch policy for validation, train() kwargs, sub-agents' weight
    digests) of a method."""
    from agents.dqn import DQNAgent
    from agents.ensemble import EnsembleAgent
    from agents.policy import DIGEST, GreedyQPolicy

    config = dataclasses.replace(entry.training.config, seed=seed)
    view = scene_view(entry.scene)
    obs_dim, n_actions = view.size(env.observation_spec()), int(env.action_spec().num_values)
    if not entry.uses:
        learner = DQNAgent(obs_dim, n_actions, config)
        return learner, GreedyQPolicy(learner, view), {"flatten": view}, {}
    context = loaders.LoadContext(
        Path(policies_dir) if policies_dir else loaders.default_policies_dir(), seed,
        vessel, registry.METHODS, vessel,
    )
    subs, sub_views = loaders.sub_agents(entry, context)
    extra = len(subs) * n_actions if entry.sees_proposals else 0
    learner = DQNAgent(obs_dim + extra, len(subs), config)
    ensemble = EnsembleAgent(learner, subs, sub_views, view, entry.sees_proposals)
    digests = {name: q.manifest[DIGEST] for name, q in zip(entry.uses, subs, strict=True)}
    return learner, ensemble, {"act": ensemble.explore_act, "flatten": ensemble.main_input}, \
        digests


def train_method(
    method: str,
    out_dir: str | Path,
    *,
    episodes: int | None = None,
    seed: int = 0,
    resume: bool = False,
    policies_dir: str | Path | None = None,
    progress: bool = True,
    checkpoint_every: int = 25,
    validate_every: int | None = None,
    command: str | None = None,
    task_kwargs: dict[str, Any] | None = None,
    validation_episodes: int | None = None,
    variant: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train ``method`` into ``out_dir``; the best-validated policy lands in ``out_dir/policy``.

    ``variant`` changes fields of the method's registry entry for this run (an ablation, e.g.
    ``{"sees_proposals": False}``); the manifest records it.

    ``validation_episodes`` (default `VALIDATION_EPISODES`) greedy episodes score each check.
    ``task_kwargs`` go to the suite (e.g. ``vessel`` for a sweep point). A method that uses
    sub-agents loads them from ``policies_dir`` (default: the shipped ones). Every input is
    checked before ``out_dir`` is created; the run holds its lock (`locked_directory`).
    Returns the manifest written with the policy.
    """
    import torch

    from agents.training import train

    entry = registry.variant(registry.check_methods([method], registry.TRAINABLE)[0],
                             variant or {})
    episodes = entry.training.episodes if episodes is None else episodes
    n_validation = VALIDATION_EPISODES if validation_episodes is None else validation_episodes
    _check_counts(episodes=(episodes, 1), validation_episodes=(n_validation, 1),
                  checkpoint_every=(checkpoint_every, 0))
    check_seed(seed)
    validate_every = validate_every or max(1, episodes // 16)
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    out_dir = Path(out_dir)
    task_kwargs = dict(task_kwargs or {})
    env = make_env(entry.training.task, seed, **task_kwargs)
    vessel = task_kwargs.get("vessel") or VesselParams.preset()
    learner, greedy, train_kwargs, digests = _learner(entry, env, seed, policies_dir, vessel)
    manifest = _manifest(entry, episodes, seed, command, digests, vessel)
    if variant:
        manifest["variant"] = dict(variant)
    validation = make_batch(entry.training.task, min(n_validation, VALIDATION_ENVS),
                            **{**task_kwargs, "terminate_on_collision": False})
    keeper = _BestPolicyKeeper(greedy, validation, seed, validate_every, episodes,
                               out_dir / "policy", learner, manifest, n_validation)
    start = time.perf_counter()
    with locked_directory(out_dir, subdirs=("policy",)):
        rows = train(env, learner, episodes, out_dir=out_dir, seed_env=reseed_env,
                     seed=seed, resume=resume, progress=progress,
                     checkpoint_every=checkpoint_every, episode_info=keeper, extra_state=keeper,
                     **train_kwargs)
        return _finish_manifest(out_dir, rows, manifest["training_command"], start)


def _check_counts(**counts: tuple[Any, int]) -> None:
    """Raise ValueError unless every ``name=(value, low)`` is an integer >= low."""
    for name, (value, low) in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def _finish_manifest(out_dir: Path, rows, command: str, start: float) -> dict[str, Any]:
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


def train_into(method: str, run_dir: Path, policies_dir: Path, **kwargs: Any) -> dict[str, Any]:
    """Train ``method`` in ``run_dir`` and install its policy as ``policies_dir/method``.

    The policies it uses are read from ``policies_dir`` too, so training a method's
    dependencies first into the same directory trains a whole stack.
    """
    manifest = train_method(method, run_dir, policies_dir=policies_dir, **kwargs)
    target = policies_dir / method
    shutil.rmtree(target, ignore_errors=True)
    copy_tree(run_dir / "policy", target)
    return manifest
