"""Training one cell of the baselines' table: a learner (SB3's PPO, A2C or DQN, or CleanRL's
DQN) on one training task with one seed, its learning curve on the run's validation scenes.

Needs the ``sb3`` extra (Stable-Baselines3, Gymnasium, torch): importing this module without
it raises the ImportError that names it. Every draw is seeded: SB3's ``seed=`` (Python, numpy,
torch, the action space) and CleanRL's seed, and the training environments from the run's
training stream (`agents.seeds.episode_seed` (seed, 0): environment i is seeded with it + i
and continues its own random stream from episode to episode), torch on one thread, so a cell
is a function of its arguments: the same parameters' bytes on every run on one machine.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import time
from collections.abc import Callable, Mapping
from typing import Any

try:
    import gymnasium
    import stable_baselines3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger
except ImportError as _err:
    raise ImportError(
        "usv_mujoco.experiments.baselines.learners needs Stable-Baselines3 and Gymnasium; "
        "install them with: pip install usv-mujoco[sb3]"
    ) from _err

# isort: split
import numpy as np

from agents import cleanrl_dqn
from agents.seeds import episode_seed
from usv_mujoco.envs.registration import env_id
from usv_mujoco.envs.sb3 import make_batch_vec_env
from usv_mujoco.experiments.baselines.plan import check_algorithm, check_task
from usv_mujoco.experiments.baselines.scoring import Act, Validator

SB3_CLASSES = {"ppo": stable_baselines3.PPO, "a2c": stable_baselines3.A2C,
               "dqn": stable_baselines3.DQN}


@dataclasses.dataclass(frozen=True)
class Cell:
    """What to train: one learner on one task with one seed."""

    algorithm: str
    task: str
    seed: int
    steps: int
    """Environment steps of the run (over all environments; SB3's on-policy learners finish
    their last rollout, so they may take a few more)."""
    hyperparameters: Mapping[str, object]
    """The learner's settings besides its library's defaults."""
    num_envs: int = 16
    checkpoints: int = 10
    validation_episodes: int = 50

    def __post_init__(self) -> None:
        check_algorithm(self.algorithm)
        check_task(self.task)


@dataclasses.dataclass(frozen=True)
class Trained:
    """A trained cell: its greedy policy and how training went."""

    act: Act
    """The final greedy policy (scaled observations -> actions)."""
    best_act: Act
    """The best-validated greedy policy (the earliest check of the highest success)."""
    best_steps: int
    """Environment steps at that check."""
    env_steps: int
    """Environment steps it trained for."""
    curve: list[tuple[int, float]]
    """(environment steps, validation success) at each check."""
    train_s: float
    """Wall time of training (s), validation checks left out."""
    validation_s: float
    """Wall time of the validation checks (s)."""
    parameters_sha256: str
    """SHA-256 of the final network's parameters (each tensor's bytes, in order)."""


def versions() -> dict[str, str]:
    """The versions of the libraries a cell's numbers depend on."""
    import mujoco

    return {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "gymnasium": gymnasium.__version__, "numpy": np.__version__,
            "mujoco": mujoco.__version__}


def parameters_sha256(module: torch.nn.Module) -> str:
    """SHA-256 of ``module``'s parameters and buffers, in their order."""
    digest = hashlib.sha256()
    for name, tensor in module.state_dict().items():
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


class _Curve:
    """Validation checks at evenly spaced environment steps, timed apart from training, and a
    copy of the best-validated network."""

    def __init__(self, cell: Cell, act_of: Callable[[Any], Act]) -> None:
        self.validator = Validator(cell.task, cell.seed, cell.validation_episodes)
        self.act_of = act_of
        self.marks = [round(cell.steps * (k + 1) / cell.checkpoints)
                      for k in range(cell.checkpoints)]
        self.points: list[tuple[int, float]] = []
        self.seconds = 0.0
        self.best: tuple[int, Any] | None = None

    def due(self, steps: int) -> bool:
        """Whether a check is due at ``steps`` environment steps (the last one at the end)."""
        return len(self.points) < len(self.marks) - 1 and steps >= self.marks[len(self.points)]

    def check(self, steps: int, network: Any) -> None:
        """Validate ``network`` (SB3's policy or CleanRL's Q-network) at ``steps``."""
        start = time.perf_counter()
        success = self.validator(self.act_of(network))
        if self.best is None or success > max(v for _, v in self.points):
            self.best = (steps, copy.deepcopy(network))
        self.points.append((steps, success))
        self.seconds += time.perf_counter() - start


def _sb3_act(policy: Any) -> Act:
    return lambda obs: policy.predict(obs, deterministic=True)[0]


def _cleanrl_act(q_network: cleanrl_dqn.QNetwork) -> Act:
    return q_network.greedy


def _train_sb3(cell: Cell, curve: _Curve) -> tuple[int, torch.nn.Module]:
    env = make_batch_vec_env(env_id(cell.task, "scaled"), n_envs=cell.num_envs,
                             env_kwargs={"threads": 1})
    model = SB3_CLASSES[cell.algorithm]("MlpPolicy", env, seed=cell.seed, device="cpu",
                                        **dict(cell.hyperparameters))
    model.set_logger(Logger(folder=None, output_formats=[]))  # SB3's own makes a /tmp folder
    env.seed(episode_seed(cell.seed, 0))  # after SB3's own env.seed(seed): the training stream

    class Checks(BaseCallback):
        def _on_step(self) -> bool:
            if curve.due(self.num_timesteps):
                curve.check(self.num_timesteps, self.model.policy)
            return True

    model.learn(total_timesteps=cell.steps, callback=Checks())
    env.close()
    return int(model.num_timesteps), model.policy


def _train_cleanrl(cell: Cell, curve: _Curve) -> tuple[int, torch.nn.Module]:
    envs = gymnasium.make_vec(f"usv_mujoco.gym:{env_id(cell.task, 'scaled')}",
                              num_envs=cell.num_envs, vectorization_mode="vector_entry_point",
                              threads=1)
    hyper = cleanrl_dqn.Hyperparameters(**dict(cell.hyperparameters))

    def progress(steps: int, q_network: cleanrl_dqn.QNetwork, epsilon: float) -> None:
        if curve.due(steps):
            curve.check(steps, q_network)

    q_network = cleanrl_dqn.train(envs, hyper, cell.steps, cell.seed, progress,
                                  env_seed=episode_seed(cell.seed, 0))
    envs.close()
    return (cell.steps // cell.num_envs) * cell.num_envs, q_network


TRAINERS: Mapping[str, Callable[[Cell, _Curve], tuple[int, torch.nn.Module]]] = {
    "ppo": _train_sb3, "a2c": _train_sb3, "dqn": _train_sb3, "cleanrl_dqn": _train_cleanrl}
ACTS: Mapping[str, Callable[[Any], Act]] = {
    "ppo": _sb3_act, "a2c": _sb3_act, "dqn": _sb3_act, "cleanrl_dqn": _cleanrl_act}


def train(cell: Cell) -> Trained:
    """Train ``cell``, validating its policy ``cell.checkpoints`` times (the last at the end)."""
    torch.set_num_threads(1)
    act_of = ACTS[cell.algorithm]
    curve = _Curve(cell, act_of)
    start = time.perf_counter()
    steps, network = TRAINERS[cell.algorithm](cell, curve)
    total = time.perf_counter() - start
    validation_before = curve.seconds
    curve.check(steps, network)
    curve.validator.close()
    with torch.no_grad():
        digest = parameters_sha256(network)
    best_steps, best = curve.best
    return Trained(act_of(network), act_of(best), best_steps, steps, curve.points,
                   total - validation_before, curve.seconds, digest)
