"""Scoring a trained learner: its greedy policy on the suite's batch, validated on the run's
validation scenes (the learning curve) and evaluated on the paper's evaluation scenes through
the package's evaluation (`usv_mujoco.experiments.runs.evaluation.play_evaluation`).

The learners see the ``Scaled`` ids' observation; `ScaledPolicy` gives them the same vector
from the batch's own observation (`usv_mujoco.envs.spaces.FlatObservation`, the code the
Gymnasium and SB3 adapters use). No torch here: the policy is a function of that vector.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from usv_mujoco.envs.spaces import FlatObservation
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.runs.evaluation import play_evaluation, summarise
from usv_mujoco.experiments.runs.records import Metrics
from usv_mujoco.experiments.runs.rollout import make_batch, run_episodes, validation_seed

Act = Callable[[np.ndarray], np.ndarray]
"""A greedy policy: actions (N,) of scaled observations (N, D) float32."""


class ScaledPolicy:
    """``act`` as a batch policy of the suite's batch: each step's observations flattened and
    scaled as the ``Scaled`` ids give them."""

    def __init__(self, act: Act, batch: Any) -> None:
        self.act_scaled = act
        self.flat = FlatObservation("scaled", batch.observation_spec(), batch.core.spec)

    def act(self, observation: Any) -> int:
        return int(self.act_scaled(self.flat.single(observation)[None])[0])

    def act_batch(self, observations: Any) -> np.ndarray:
        return np.asarray(self.act_scaled(self.flat.batch(observations)))

    def reset(self) -> None:
        pass


def _scenes() -> Any:
    """The scenes' readings the ``Scaled`` ids train on (the default profile's)."""
    return registry.profile(None).scenes


class Validator:
    """Greedy success on validation episodes ``0 .. episodes - 1`` of a run seeded ``seed``
    (`validation_seed`: apart from its training and from the evaluation scenes), collisions
    counted without ending an episode, as the package's own training validates."""

    def __init__(self, task: str, seed: int, episodes: int) -> None:
        self.batch = make_batch(task, min(episodes, 64), terminate_on_collision=False,
                                profile=_scenes())
        self.seeds = [validation_seed(seed, i) for i in range(episodes)]

    def __call__(self, act: Act) -> float:
        played = run_episodes(self.batch, ScaledPolicy(act, self.batch), self.seeds)
        return sum(p.flags.success for p in played) / len(played)

    def close(self) -> None:
        self.batch.close()


def evaluate(act: Act, task: str, seed: int, episodes: int) -> Metrics:
    """The metrics of ``act`` on ``episodes`` evaluation scenes of ``task`` seeded ``seed``:
    the scenes, batch and summary of `usv_mujoco.experiments.runs.evaluation.evaluate`."""
    results = play_evaluation(lambda batch: ScaledPolicy(act, batch), task, seed,
                              list(range(episodes)), {"profile": _scenes()})
    return summarise(results)


def evaluate_variants(act: Act, tasks: Sequence[str], seed: int,
                      episodes: int) -> dict[str, Metrics]:
    """`evaluate` on each of ``tasks``."""
    return {task: evaluate(act, task, seed, episodes) for task in tasks}
