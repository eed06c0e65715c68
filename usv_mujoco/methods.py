"""The methods of the paper, wired between the suite and the generic learners in `agents/`.

This application layer is the only place that knows both: it turns suite observations into the
flat, scaled vectors the learners see (one `ObservationView` per scene), holds each method's
training task, hyper-parameters and budget, trains with `agents.training.train`, and loads
saved policies back as objects with ``act(observation) -> action``.

| method             | trains in            | learner                          | paper budget |
|--------------------|----------------------|----------------------------------|--------------|
| obstacle_avoidance | obstacle_avoidance   | PER-DDQN sub-agent "CA"          | 800          |
| goal_approaching   | goal_approaching     | PER-DDQN sub-agent "TA"          | 800          |
| ensemble           | path_planning        | PER-DDQN main agent over CA, TA  | 800          |
| per_ddqn           | path_planning        | single-objective PER-DDQN        | 2400         |
| dueling_dqn        | path_planning        | dueling DQN (uniform replay)     | 2400         |
| linear_voting      | (uses CA and TA)     | min-max normalised Q sum         | -            |
| rank_voting        | (uses CA and TA)     | Borda rank sum                   | -            |
| astar_orca         | (no learning)        | A* + ORCA planner                | -            |
| random             | (no learning)        | uniform random course            | -            |
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents import dqn
from agents.checkpoint import atomic_write_text
from agents.dqn import DQNAgent, DQNConfig
from agents.ensemble import EnsembleAgent
from agents.policy import GreedyQPolicy, PolicyLoadError, load_q_function, save_policy
from agents.training import episode_seed, train
from agents.voting import VotingPolicy
from usv_mujoco import __version__, suite
from usv_mujoco.params import VesselParams
from usv_mujoco.suite import scene
from usv_mujoco.suite.usv import SCENE_OBSERVATIONS

SUB_AGENTS = ("obstacle_avoidance", "goal_approaching")
"""The two sub-agents, in the ensemble's action order: "CA" then "TA"."""
SUB_AGENT_NAMES = ("CA", "TA")
"""The paper's names of the sub-agents."""

_POSITION_KEYS = frozenset({"usv_positions", "obstacle_positions", "goal_offset"})


class ObservationView:
    """A scene's observation entries as one flat float32 vector for a learner.

    Positions are scaled by the arena's half size, and obstacle positions are taken relative
    to the vessel's own position at t (the suite observes them in the world frame, as the
    paper does): a collision risk then looks the same wherever in the arena it happens,
    which is what lets a small network learn avoidance in a few hundred episodes. Applied to
    a main-scene observation it extracts a sub-scene's view (its keys are a subset), which is
    how the ensemble and the voting rules query the sub-agents.
    """

    def __init__(self, keys: Sequence[str]) -> None:
        self.keys = tuple(keys)
        self._scale = 1.0 / scene.ARENA_HALF_SIZE_M

    def __call__(self, observation: Any) -> np.ndarray:
        parts = []
        own = np.asarray(observation["usv_positions"], dtype=np.float32)[-1]
        for key in self.keys:
            value = np.asarray(observation[key], dtype=np.float32)
            if key == "obstacle_positions":
                value = value - own
            if key in _POSITION_KEYS:
                value = value * self._scale
            parts.append(value.ravel())
        return np.concatenate(parts)

    def size(self, observation_spec: Any) -> int:
        """Length of the flat vector for an observation spec."""
        return int(sum(np.prod(observation_spec[key].shape) for key in self.keys))


def scene_view(scene_name: str) -> ObservationView:
    """The view of a scene (``obstacle_avoidance``, ``goal_approaching``, ``path_planning``)."""
    return ObservationView(SCENE_OBSERVATIONS[scene_name])


@dataclasses.dataclass(frozen=True)
class TrainingSpec:
    """How one trainable method is trained."""

    task: str
    """Suite task it trains in."""
    scene: str
    """Scene whose observation view its learner sees."""
    config: DQNConfig
    """Hyper-parameters (the paper's Table 2 where it gives them)."""
    episodes: int
    """The paper's training budget (episodes)."""


_TUNED = {"train_frequency": 4, "target_update_interval": 250}
"""Beyond Table 2, tuned here on the obstacle scene: one gradient update per 4 environment
steps and a target copy every 250 updates. With an update every step the greedy validation
success peaked at 0.8 and then collapsed to 0.14-0.34; with these it climbs to 0.94-1.0."""


def _config(base: DQNConfig, **changes: Any) -> DQNConfig:
    return dataclasses.replace(base, **_TUNED, **changes)


TRAINING = {
    "obstacle_avoidance": TrainingSpec(
        "obstacle_avoidance", "obstacle_avoidance",
        _config(dqn.OBSTACLE_SCENE, beta_anneal_steps=40_000), 800,
    ),
    "goal_approaching": TrainingSpec(
        "goal_approaching", "goal_approaching",
        _config(dqn.GOAL_SCENE, beta_anneal_steps=45_000), 800,
    ),
    "ensemble": TrainingSpec(
        "path_planning", "path_planning", _config(dqn.MAIN_SCENE, beta_anneal_steps=75_000), 800,
    ),
    "per_ddqn": TrainingSpec(
        "path_planning", "path_planning",
        _config(dqn.MAIN_SCENE, epsilon_decay_steps=20_000, beta_anneal_steps=200_000), 2400,
    ),
    "dueling_dqn": TrainingSpec(
        "path_planning", "path_planning",
        _config(dqn.MAIN_SCENE, epsilon_decay_steps=20_000, beta_anneal_steps=200_000,
                dueling=True, prioritized=False),
        2400,
    ),
}
"""Trainable methods. The single-objective baselines get the paper's 3x budget and a slower
epsilon decay to explore it; the dueling DQN is the paper's plain dueling baseline (no PER).
The importance-sampling exponent reaches 1 at about the environment steps a method's budget
takes (measured: some 50 steps per obstacle-scene episode, 90 per main-scene episode)."""

EVALUATION_METHODS = (
    "ensemble", "linear_voting", "rank_voting", "per_ddqn", "dueling_dqn", "astar_orca",
    "random", *SUB_AGENTS,
)
"""Methods `load_method` builds for evaluation (the sub-agents for their own scenes)."""


def required_keys(method: str) -> tuple[str, ...]:
    """Observation keys a method reads; a task must provide them all."""
    _check_method(method, EVALUATION_METHODS)
    if method in TRAINING and method not in ("ensemble",):
        return SCENE_OBSERVATIONS[TRAINING[method].scene]
    if method == "random":
        return ()
    return SCENE_OBSERVATIONS["path_planning"]


def _check_method(method: str, valid: Sequence[str]) -> None:
    if method not in valid:
        raise ValueError(f"unknown method {method!r}; valid methods: {list(valid)}")


def default_policies_dir() -> Path:
    """The shipped policies, under ``assets/policies``."""
    from usv_mujoco.vessel import assets_dir

    return assets_dir() / "policies"


def make_env(task: str, seed: int, **task_kwargs: Any):
    """A suite environment of the usv domain."""
    return suite.load("usv", task, task_kwargs={"random": seed, **task_kwargs})


def episode_info(env) -> dict[str, Any]:
    """Per-episode metrics from the task's flags (``success`` drives the training curve)."""
    flags = env.task.flags
    return {
        "success": int(flags.success),
        "goal_reached": int(flags.goal_reached),
        "collided": int(flags.collided),
        "path_length_m": round(flags.path_length_m, 4),
    }


def reseed_env(env, seed: int) -> None:
    """Reseed the task's random state (the scene of the next episode) from ``seed``."""
    env.task.random.seed(seed % 2**32)


VALIDATION_EPISODES = 100
"""Greedy validation episodes per check; the best-validated network becomes the policy. With
50, picking the best of 16 checks was optimistic by several points (an obstacle sub-agent
validated at 1.0 scored 97.5% on 200 held-out scenes)."""


def validation_seed(seed: int, episode: int) -> int:
    """Scene seed of validation episode ``episode``: a stream apart from evaluation seeds."""
    return int(np.random.SeedSequence([seed, 0x5EED, episode]).generate_state(1)[0])


class _BestPolicyKeeper:
    """Per-episode metrics; every ``every`` episodes a greedy validation, keeping the best.

    DQN's greedy performance wanders during training; the policy written is the network that
    did best on ``VALIDATION_EPISODES`` held-out scenes (never the evaluation scenes).
    """

    def __init__(self, act, task: str, seed: int, every: int, out: Path, learner, manifest,
                 start_episode: int, total: int, task_kwargs: dict[str, Any],
                 resume: bool, episodes: int) -> None:
        self.act, self.seed, self.every, self.out = act, seed, every, out
        self.validation_episodes = episodes
        self.learner, self.manifest = learner, manifest
        self.episode, self.total = start_episode, total
        self.env = make_env(task, 0, **{**task_kwargs, "terminate_on_collision": False})
        saved = out / "manifest.json"
        resumed = resume and start_episode > 0 and saved.exists()
        self.best = json.loads(saved.read_text())["validation_success"] if resumed else -1.0

    def validate(self) -> float:
        from usv_mujoco.evaluation import run_episode

        class Greedy:
            act = staticmethod(self.act)

            def reset(self) -> None:
                """Stateless."""

        wins = 0
        for i in range(self.validation_episodes):
            flags, _ = run_episode(self.env, Greedy(), validation_seed(self.seed, i))
            wins += flags.success
        return wins / self.validation_episodes

    def __call__(self, env) -> dict[str, Any]:
        info = episode_info(env)
        self.episode += 1
        if self.episode % self.every == 0 or self.episode == self.total:
            score = self.validate()
            info["validation_success"] = score
            if score > self.best:
                self.best = score
                save_policy(self.out, self.learner, {
                    **self.manifest, "validation_success": score,
                    "validation_episode": self.episode,
                    "validation_episodes": self.validation_episodes,
                })
        return info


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
) -> dict[str, Any]:
    """Train ``method`` into ``out_dir``; the best-validated policy lands in ``out_dir/policy``.

    ``validation_episodes`` (default `VALIDATION_EPISODES`) greedy episodes score each check.

    ``task_kwargs`` go to the suite (e.g. ``vessel`` for a sweep point). The ensemble needs
    trained sub-agents from ``policies_dir`` (default: the shipped ones).
    Returns the manifest written with the policy.
    """
    _check_method(method, list(TRAINING))
    spec = TRAINING[method]
    episodes = spec.episodes if episodes is None else int(episodes)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    validate_every = validate_every or max(1, episodes // 16)
    n_validation = VALIDATION_EPISODES if validation_episodes is None else validation_episodes
    if n_validation < 1:
        raise ValueError(f"validation_episodes must be >= 1, got {n_validation}")
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    task_kwargs = dict(task_kwargs or {})
    env = make_env(spec.task, seed, **task_kwargs)
    view = scene_view(spec.scene)
    obs_dim = view.size(env.observation_spec())
    config = dataclasses.replace(spec.config, seed=seed)
    manifest = {
        "method": method,
        "task": spec.task,
        "observation_keys": list(view.keys),
        "observation_view": "usv_mujoco.methods.ObservationView",
        "training_command": command or shlex.join(sys.argv),
        "seed": seed,
        "episodes": episodes,
        "package_version": __version__,
    }
    if method == "ensemble":
        manifest["sub_agents"] = dict(zip(SUB_AGENT_NAMES, SUB_AGENTS, strict=True))
    done = 0
    if resume and (out_dir / "metrics.csv").exists() and (out_dir / "checkpoint.pt").exists():
        done = len((out_dir / "metrics.csv").read_text().strip().splitlines()) - 1
    start = time.perf_counter()
    common = dict(
        out_dir=out_dir, flatten=view, seed_env=reseed_env, seed=seed, resume=resume,
        progress=progress, checkpoint_every=checkpoint_every,
    )
    if method == "ensemble":
        subs, sub_views = load_sub_agents(policies_dir)
        learner = DQNAgent(obs_dim, len(subs), config)
        ensemble = EnsembleAgent(learner, subs, sub_views, view, SUB_AGENT_NAMES)
        keeper = _BestPolicyKeeper(lambda obs: ensemble.act(obs), spec.task, seed,
                                   validate_every, out_dir / "policy", learner, manifest,
                                   done, episodes, task_kwargs, resume, n_validation)
        rows = train(env, learner, episodes, act=ensemble.explore_act,
                     on_episode_start=ensemble.reset, episode_info=keeper, **common)
    else:
        learner = DQNAgent(obs_dim, int(env.action_spec().num_values), config)
        keeper = _BestPolicyKeeper(lambda obs: learner.act(view(obs)), spec.task, seed,
                                   validate_every, out_dir / "policy", learner, manifest,
                                   done, episodes, task_kwargs, resume, n_validation)
        rows = train(env, learner, episodes, episode_info=keeper, **common)
    recent = rows[-100:]
    final = json.loads((out_dir / "policy" / "manifest.json").read_text())
    final.update({
        "episodes": len(rows),
        "training_command": manifest["training_command"],
        "wall_time_s": round(float(rows[-1]["wall_time_s"]), 1),
        "session_wall_time_s": round(time.perf_counter() - start, 1),
        "final_training_success": round(float(np.mean([r["success"] for r in recent])), 4),
        "final_training_success_window": len(recent),
    })
    atomic_write_text(out_dir / "policy" / "manifest.json",
                      json.dumps(final, indent=2, sort_keys=True) + "\n")
    return final


def _load_checked(policies_dir: Path, method: str):
    directory = policies_dir / method
    view = scene_view(TRAINING[method].scene)
    q = load_q_function(directory)
    keys = q.manifest.get("observation_keys")
    if keys != list(view.keys):
        raise PolicyLoadError(
            directory, f"observation keys {keys} do not match the suite's {list(view.keys)}"
        )
    if q.manifest.get("method") != method:
        raise PolicyLoadError(directory, f"manifest method {q.manifest.get('method')!r}")
    env = make_env(TRAINING[method].task, 0)
    expected = view.size(env.observation_spec())
    n_actions = int(env.action_spec().num_values) if method != "ensemble" else len(SUB_AGENTS)
    if q.manifest["obs_dim"] != expected or q.manifest["n_actions"] != n_actions:
        raise PolicyLoadError(
            directory,
            f"sizes obs_dim={q.manifest['obs_dim']}, n_actions={q.manifest['n_actions']} do "
            f"not match the suite's {expected}, {n_actions}",
        )
    return q, view


def load_sub_agents(policies_dir: str | Path | None = None):
    """The CA and TA sub-agents (Q functions) with their views of a main-scene observation."""
    policies_dir = Path(policies_dir) if policies_dir else default_policies_dir()
    loaded = [_load_checked(policies_dir, name) for name in SUB_AGENTS]
    return [q for q, _ in loaded], [view for _, view in loaded]


class RandomPolicy:
    """Uniformly random course, seeded per episode; a floor for every other method."""

    def __init__(self, seed: int = 0) -> None:
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self.choices: list[int] = []

    def act(self, observation: Any) -> int:
        return int(self._rng.integers(len(scene.ACTION_COURSES_RAD)))

    def seed_episode(self, episode_seed: int) -> None:
        """Restart the action stream for an episode, so results do not depend on order."""
        self._rng = np.random.default_rng([self._seed, episode_seed])

    def reset(self) -> None:
        """Nothing else to reset."""


def load_method(
    method: str,
    policies_dir: str | Path | None = None,
    seed: int = 0,
    vessel: VesselParams | None = None,
):
    """A policy for ``method`` with ``act(observation)``, ``reset()`` and ``choices``.

    ``vessel`` (default: the paper preset) sizes the A* + ORCA planner's hull.
    """
    _check_method(method, EVALUATION_METHODS)
    policies_dir = Path(policies_dir) if policies_dir else default_policies_dir()
    if method == "random":
        return RandomPolicy(seed)
    if method == "astar_orca":
        from usv_mujoco.planners import AStarOrcaPlanner

        return AStarOrcaPlanner((vessel or VesselParams.preset()).hull_radius)
    if method in ("per_ddqn", "dueling_dqn", *SUB_AGENTS):
        q, view = _load_checked(policies_dir, method)
        return GreedyQPolicy(q, view)
    subs, sub_views = load_sub_agents(policies_dir)
    if method == "ensemble":
        main, view = _load_checked(policies_dir, "ensemble")
        return EnsembleAgent(main, subs, sub_views, view, SUB_AGENT_NAMES)
    return VotingPolicy(subs, sub_views, rule=method.removesuffix("_voting"))


__all__ = [
    "EVALUATION_METHODS",
    "ObservationView",
    "TRAINING",
    "episode_seed",
    "load_method",
    "load_sub_agents",
    "scene_view",
    "train_method",
]
