"""CleanRL's DQN (its ``dqn.py``) on a vector environment: the algorithm of
``examples/cleanrl_dqn_batch.py``, here so that the example and the baselines job
(``usv-mujoco baselines``) train the same code.

The vector environment is anything with Gymnasium's vector API (``reset(seed=)``, ``step``,
``single_observation_space``, ``single_action_space``, ``action_space``) and next-step
autoreset: an environment that ended restarts on the following step, whose transition crosses
two episodes and is not stored. Every random draw comes from ``seed`` (torch's generator, a
numpy ``Generator`` for exploration and replay, the environments and the action space), and
torch runs on one thread, so a run is a function of its arguments.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn, optim


@dataclasses.dataclass(frozen=True)
class Hyperparameters:
    """CleanRL DQN's learning settings (its defaults, the batch's step counts)."""

    learning_rate: float = 5e-4
    """the learning rate of the optimizer"""
    buffer_size: int = 100_000
    """the replay memory buffer size"""
    gamma: float = 0.99
    """the discount factor gamma"""
    tau: float = 1.0
    """the target network update rate (1: copy)"""
    target_network_frequency: int = 1_000
    """environment steps between two target network updates"""
    batch_size: int = 128
    """the batch size of sample from the replay memory"""
    start_e: float = 1.0
    """the starting epsilon for exploration"""
    end_e: float = 0.05
    """the ending epsilon for exploration"""
    exploration_fraction: float = 0.3
    """the fraction of `total_timesteps` it takes from start_e to go end_e"""
    learning_starts: int = 2_000
    """environment steps before learning starts"""
    train_frequency: int = 4
    """environment steps per gradient step (each batch step makes num_envs of them)"""


class QNetwork(nn.Module):
    """Q values of the discrete actions: a 256 x 256 MLP."""

    def __init__(self, observation_size: int, actions: int) -> None:
        super().__init__()
        self.network = nn.Sequential(
            nn.Linear(observation_size, 256),
            nn.ReLU(),
            nn.Linear(256, 256),
            nn.ReLU(),
            nn.Linear(256, actions),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.network(x)

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """The greedy actions (N,) of observations (N, D)."""
        with torch.no_grad():
            return self(torch.as_tensor(obs)).argmax(dim=1).numpy()


def linear_schedule(start_e: float, end_e: float, duration: int, t: int) -> float:
    """Epsilon at step ``t``: from ``start_e`` linearly to ``end_e`` over ``duration`` steps."""
    slope = (end_e - start_e) / duration
    return max(slope * t + start_e, end_e)


class ReplayBuffer:
    """A ring buffer of transitions, observations in the space's own dtype (float32 here)."""

    def __init__(self, size: int, shape: tuple[int, ...], dtype: np.dtype) -> None:
        self.obs, self.next_obs = np.zeros((size, *shape), dtype), np.zeros((size, *shape), dtype)
        self.actions = np.zeros(size, np.int64)
        self.rewards, self.dones = np.zeros(size, np.float32), np.zeros(size, np.float32)
        self.size, self.count = size, 0

    def add(self, obs, next_obs, actions, rewards, terminations) -> None:
        """Store a batch of transitions (truncation is not an end: it bootstraps)."""
        rows = np.arange(self.count, self.count + len(obs)) % self.size
        self.obs[rows], self.next_obs[rows], self.actions[rows] = obs, next_obs, actions
        self.rewards[rows], self.dones[rows] = rewards, terminations
        self.count += len(obs)

    def sample(self, batch_size: int, rng: np.random.Generator):
        rows = rng.integers(min(self.count, self.size), size=batch_size)
        return tuple(torch.as_tensor(a[rows]) for a in (
            self.obs, self.actions, self.rewards, self.next_obs, self.dones))


Progress = Callable[[int, QNetwork, float], None]
"""Called after each batch step: ``(env steps so far, the Q-network, epsilon)``."""


class Learner:
    """The Q-network, its target, the optimizer and the replay memory of one run."""

    def __init__(self, envs: Any, hyper: Hyperparameters) -> None:
        space = envs.single_observation_space
        actions = int(envs.single_action_space.n)
        self.hyper = hyper
        self.q_network = QNetwork(int(np.prod(space.shape)), actions)
        self.target_network = QNetwork(int(np.prod(space.shape)), actions)
        self.target_network.load_state_dict(self.q_network.state_dict())
        self.optimizer = optim.Adam(self.q_network.parameters(), lr=hyper.learning_rate)
        self.rb = ReplayBuffer(hyper.buffer_size, space.shape, space.dtype)

    def update(self, rng: np.random.Generator) -> None:
        """One gradient step on a sampled batch: the TD error against the target network."""
        b_obs, b_actions, b_rewards, b_next_obs, b_dones = self.rb.sample(
            self.hyper.batch_size, rng)
        with torch.no_grad():
            target_max = self.target_network(b_next_obs).max(dim=1).values
            td_target = b_rewards + self.hyper.gamma * target_max * (1 - b_dones)
        old_val = self.q_network(b_obs).gather(1, b_actions[:, None]).squeeze(1)
        loss = F.mse_loss(td_target, old_val)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()

    def sync_target(self) -> None:
        """Move the target network towards the Q-network (``tau``: 1 copies it)."""
        tau = self.hyper.tau
        for target_param, param in zip(self.target_network.parameters(),
                                       self.q_network.parameters(), strict=True):
            target_param.data.copy_(tau * param.data + (1.0 - tau) * target_param.data)


def train(envs: Any, hyper: Hyperparameters, total_timesteps: int, seed: int,
          progress: Progress | None = None, env_seed: int | None = None) -> QNetwork:
    """Train a DQN for ``total_timesteps`` environment steps (over all environments) of
    ``envs``, seeded ``seed`` (the environments ``env_seed``, default ``seed``: environment i
    ``env_seed + i``); returns the Q-network."""
    torch.manual_seed(seed)
    torch.set_num_threads(1)  # a small MLP: more threads only contend with the simulator
    rng = np.random.default_rng(seed)
    learner = Learner(envs, hyper)
    num_envs = envs.num_envs
    obs, _ = envs.reset(seed=seed if env_seed is None else env_seed)
    envs.action_space.seed(seed)
    autoreset = np.zeros(num_envs, dtype=bool)  # these envs restart on this step
    duration = int(hyper.exploration_fraction * total_timesteps)
    for iteration in range(total_timesteps // num_envs):
        global_step = iteration * num_envs
        # epsilon-greedy actions
        epsilon = linear_schedule(hyper.start_e, hyper.end_e, duration, global_step)
        explore = rng.random(num_envs) < epsilon
        actions = np.where(explore, envs.action_space.sample(), learner.q_network.greedy(obs))
        next_obs, rewards, terminations, truncations, _ = envs.step(actions)
        # store the transitions that stay within one episode: with next-step autoreset the
        # step after an end only starts the new episode
        keep = ~autoreset
        learner.rb.add(obs[keep], next_obs[keep], actions[keep], rewards[keep],
                       terminations[keep])
        obs, autoreset = next_obs, terminations | truncations
        if global_step >= hyper.learning_starts:
            for _ in range(max(1, num_envs // hyper.train_frequency)):
                learner.update(rng)
            # update the target network, every target_network_frequency environment steps
            every = hyper.target_network_frequency
            if global_step // every != (global_step + num_envs) // every:
                learner.sync_target()
        if progress is not None:
            progress(global_step + num_envs, learner.q_network, epsilon)
    return learner.q_network
