"""PER-DDQN: double DQN (van Hasselt et al. 2016) with prioritised replay and optional dueling.

Reproducibility: every random draw comes from generators seeded by ``DQNConfig.seed`` (a numpy
generator for exploration, another for replay sampling, and the torch seed for weight
initialisation), so the same seed on the same machine gives the same run. Multi-threaded CPU
kernels may reduce in a different order between runs; call ``torch.set_num_threads(1)`` when
bitwise-identical results matter.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.config import DQNConfig
from agents.networks import build_q_network, q_values
from agents.replay import PrioritizedReplayBuffer, UniformReplayBuffer


def double_dqn_targets(
    q_online_next: torch.Tensor,
    q_target_next: torch.Tensor,
    rewards: torch.Tensor,
    discounts: torch.Tensor,
    gamma: float,
) -> torch.Tensor:
    """``y = r + gamma * discount * Q_target(s', argmax_a Q_online(s', a))``, actions on the
    last axis (batches (B, A), or (K, B, A) for stacked networks).

    Passing the target network's values as ``q_online_next`` too gives the plain DQN target
    ``r + gamma * discount * max_a Q_target(s', a)``.
    """
    next_actions = q_online_next.argmax(dim=-1, keepdim=True)
    next_values = q_target_next.gather(-1, next_actions).squeeze(-1)
    return rewards + gamma * discounts * next_values


@dataclass
class _Counters:
    env_steps: int = 0
    updates: int = 0


class DQNAgent:
    """Epsilon-greedy double-DQN learner over flat float32 observations and discrete actions."""

    def __init__(self, obs_dim: int, n_actions: int, config: DQNConfig | None = None) -> None:
        config = config or DQNConfig()
        self.obs_dim = obs_dim
        self.n_actions = n_actions
        self.config = config
        seeds = np.random.SeedSequence(config.seed).spawn(2)
        self._rng = np.random.default_rng(seeds[0])  # exploration
        replay_rng = np.random.default_rng(seeds[1])
        with torch.random.fork_rng(devices=[]):  # seed the init without touching global state
            torch.manual_seed(config.seed)
            self.online = build_q_network(obs_dim, n_actions, config.hidden_sizes, config.dueling)
            self.target = build_q_network(obs_dim, n_actions, config.hidden_sizes, config.dueling)
        self.target.load_state_dict(self.online.state_dict())
        self.target.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=config.learning_rate)
        if config.prioritized:
            self.buffer: PrioritizedReplayBuffer | UniformReplayBuffer = PrioritizedReplayBuffer(
                config.buffer_capacity, obs_dim, config.per_alpha, config.per_eps, rng=replay_rng
            )
        else:
            self.buffer = UniformReplayBuffer(config.buffer_capacity, obs_dim, rng=replay_rng)
        self.counters = _Counters()

    # -- schedules -------------------------------------------------------------------------
    @property
    def epsilon(self) -> float:
        """Exploration rate, linear in environment steps."""
        c = self.config
        fraction = min(1.0, self.counters.env_steps / max(1, c.epsilon_decay_steps))
        return c.epsilon_start + fraction * (c.epsilon_end - c.epsilon_start)

    @property
    def beta(self) -> float:
        """Importance-sampling exponent, linear in environment steps from beta_start to 1."""
        c = self.config
        fraction = min(1.0, self.counters.env_steps / max(1, c.beta_anneal_steps))
        return c.per_beta_start + fraction * (1.0 - c.per_beta_start)

    # -- acting ----------------------------------------------------------------------------
    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Online-network Q values for one observation ``(obs_dim,)`` or a batch (see
        `agents.networks.q_values`)."""
        return q_values(self.online, obs)

    def act(self, obs: np.ndarray, explore: bool = False) -> int:
        """Greedy action, or with probability epsilon (when exploring) a uniform random one."""
        random = self.random_action() if explore else None
        return int(np.argmax(self.q_values(obs))) if random is None else random

    def random_action(self) -> int | None:
        """With probability epsilon a uniform random action, else None (act greedily): the
        exploration draw of one epsilon-greedy step."""
        if self._rng.random() < self.epsilon:
            return int(self._rng.integers(self.n_actions))
        return None

    # -- learning --------------------------------------------------------------------------
    def observe(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, discount: float
    ) -> float | None:
        """Store a transition and, when the schedule says so, train; returns the loss if it did.

        ``discount`` is the environment's (dm_env) discount: 0 at a terminal step, 1 when an
        episode is merely truncated, so time limits still bootstrap.
        """
        return self.update() if self.store(obs, action, reward, next_obs, discount) else None

    def store(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, discount: float
    ) -> bool:
        """Store a transition and count the environment step; whether an update is due now."""
        self.buffer.add(obs, action, reward, next_obs, discount)
        self.counters.env_steps += 1
        c = self.config
        return (
            self.counters.env_steps >= c.learning_starts
            and self.counters.env_steps % c.train_frequency == 0
            and len(self.buffer) >= c.batch_size
        )

    def update(self) -> float:
        """One gradient step on a replay batch; returns the weighted Huber loss."""
        c = self.config
        batch = self.buffer.sample(c.batch_size, self.beta)
        obs = torch.from_numpy(batch.obs)
        next_obs = torch.from_numpy(batch.next_obs)
        actions = torch.from_numpy(batch.actions)
        rewards = torch.from_numpy(batch.rewards)
        discounts = torch.from_numpy(batch.discounts)
        weights = torch.from_numpy(batch.weights)

        with torch.no_grad():
            q_target_next = self.target(next_obs)
            q_select_next = self.online(next_obs) if c.double else q_target_next
            targets = double_dqn_targets(q_select_next, q_target_next, rewards, discounts, c.gamma)
        q_taken = self.online(obs).gather(1, actions.unsqueeze(1)).squeeze(1)
        elementwise = F.huber_loss(q_taken, targets, reduction="none", delta=c.huber_delta)
        loss = (weights * elementwise).mean()

        self.optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.online.parameters(), c.max_grad_norm)
        self.optimizer.step()

        self.buffer.update_priorities(batch.indices, (targets - q_taken).detach().numpy())
        self.counters.updates += 1
        if self.counters.updates % c.target_update_interval == 0:
            with torch.no_grad():
                for target, online in zip(
                    self.target.parameters(), self.online.parameters(), strict=True
                ):
                    # tau = 1 gives an exact copy: target * 0 + online * 1.
                    target.mul_(1.0 - c.tau).add_(online, alpha=c.tau)
        return loss.item()

    # -- checkpointing ---------------------------------------------------------------------
    def state_dict(self, include_buffer: bool = True) -> dict[str, Any]:
        """Everything needed to continue training bit-for-bit (the buffer is optional).

        The agent draws no torch random numbers after initialisation, so the torch RNG is not
        part of its state; training loops that use torch randomness save it themselves.
        """
        state: dict[str, Any] = {
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "config": asdict(self.config),
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "counters": asdict(self.counters),
            "rng": self._rng.bit_generator.state,
        }
        if include_buffer:
            state["buffer"] = self.buffer.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a ``state_dict`` of an agent with the same sizes and config.

        Raises ``ValueError`` naming what differs (sizes, config fields), ``KeyError`` for a
        missing entry, ``RuntimeError`` (from torch) for tensors of the wrong shape.
        """
        for key, mine in (("obs_dim", self.obs_dim), ("n_actions", self.n_actions)):
            if state[key] != mine:
                raise ValueError(f"{key} mismatch: saved {state[key]}, this agent {mine}")
        differing = {k: (v, state["config"].get(k)) for k, v in asdict(self.config).items()}
        differing = {k: pair for k, pair in differing.items() if pair[0] != pair[1]}
        if differing:
            details = ", ".join(f"{k}: saved {s!r}, here {m!r}" for k, (m, s) in differing.items())
            raise ValueError(f"config mismatch ({details})")
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.counters = _Counters(**state["counters"])
        self._rng.bit_generator.state = state["rng"]
        if "buffer" in state:
            self.buffer.load_state_dict(state["buffer"])
