"""PER-DDQN: double DQN (van Hasselt et al. 2016) with prioritised replay and optional dueling.

One learner, `DQNGroup`: K members (the training seeds of one method, or one seed) trained as
one batched computation. A network this small costs per-operation overhead, not arithmetic, so
K updates cost little more than one when they are one computation: the K online and target
networks are `StackedQNetworks`, one forward/backward pass serves all of them, one
``torch.optim.Adam`` steps every member's parameters. Everything else is each member's own:
its config, exploration generator, replay buffer and counters, and its schedule (epsilon,
beta, learning starts, one update per ``train_frequency`` of *its* steps, its target copies).
`DQNAgent` is a group of one (or member k of a group) seen as a single agent.

Member k's run is a function of its own seed: its rows of every batched product are computed
from its own weights and data only, and members that are not due for an update are masked out
of it, not left out (the computation keeps its shape; their parameters get no gradient, so
Adam leaves their weights, moments and step count as they were), so which other members share
the group does not change its bits.

Reproducibility: every random draw comes from generators seeded by ``DQNConfig.seed`` (a numpy
generator for exploration, another for replay sampling, and the torch seed for weight
initialisation), so the same seed on the same machine gives the same run. Multi-threaded CPU
kernels may reduce in a different order between runs; call ``torch.set_num_threads(1)`` when
bitwise-identical results matter.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.config import DQNConfig
from agents.networks import FORWARD_ROWS, StackedQNetworks, build_q_network
from agents.replay import PrioritizedReplayBuffer, UniformReplayBuffer

_LATER_FIELDS = {"loss": "huber"}
"""Config fields added after checkpoints were first written, with the value every earlier
checkpoint trained with (a checkpoint without one resumes as that)."""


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
class Counters:
    """A member's progress: environment steps stored and gradient updates made."""

    env_steps: int = 0
    updates: int = 0


class DQNGroup:
    """Epsilon-greedy double-DQN learners, one per config, stepped and updated together.

    The configs must agree on everything but ``seed`` (one architecture, one schedule). The
    weights are ``online`` and ``target`` (`StackedQNetworks`, network k member k's);
    ``networks[k]`` and ``target_networks[k]`` are member k's as modules whose parameters are
    views of those rows. Member k is ``members[k]``, a `DQNAgent` whose ``state_dict`` is a
    single agent's.
    """

    def __init__(self, obs_dim: int, n_actions: int, configs: Sequence[DQNConfig]) -> None:
        if not configs:
            raise ValueError("a group needs at least one member")
        if len({dataclasses.replace(c, seed=0) for c in configs}) != 1:
            raise ValueError("a group's configs may differ only in their seed")
        self.config, self.configs = configs[0], list(configs)
        self.obs_dim, self.n_actions = obs_dim, n_actions
        self._rngs, self.buffers, self.counters = [], [], []
        online, target = [], []
        for config in configs:
            seeds = np.random.SeedSequence(config.seed).spawn(2)
            self._rngs.append(np.random.default_rng(seeds[0]))  # exploration
            self.buffers.append(_buffer(config, obs_dim, np.random.default_rng(seeds[1])))
            self.counters.append(Counters())
            for nets, net in zip((online, target), _networks(config, obs_dim, n_actions),
                                 strict=True):
                nets.append(net)
        self.online, self.target = StackedQNetworks(online), StackedQNetworks(target)
        for p in self.online.params:
            p.requires_grad_(True)
        flat = self.online.flatten()  # the stacked weights: views of its columns
        for k, (net, copy) in enumerate(zip(online, target, strict=True)):
            self.online.bind(net, k)
            self.target.bind(copy.requires_grad_(False), k)
        self.networks, self.target_networks = online, target
        self._sizes = [p[0].numel() for p in self.online.params]
        self._flat_params = [nn.Parameter(row) for row in flat]  # member k's weights, in place
        # The same arithmetic (and bits) either way; one tensor steps faster in a loop.
        self.optimizer = torch.optim.Adam(self._flat_params, lr=self.config.learning_rate,
                                          foreach=len(configs) > 1)
        self.members = [DQNAgent.member_of(self, k) for k in range(len(configs))]

    def __len__(self) -> int:
        return len(self.configs)

    # -- schedules -------------------------------------------------------------------------
    def epsilon(self, member: int) -> float:
        """Member ``member``'s exploration rate now, linear in its environment steps."""
        c = self.config
        fraction = min(1.0, self.counters[member].env_steps / max(1, c.epsilon_decay_steps))
        return c.epsilon_start + fraction * (c.epsilon_end - c.epsilon_start)

    def beta(self, member: int) -> float:
        """Member ``member``'s importance-sampling exponent, linear in its environment steps
        from beta_start to 1."""
        c = self.config
        fraction = min(1.0, self.counters[member].env_steps / max(1, c.beta_anneal_steps))
        return c.per_beta_start + fraction * (1.0 - c.per_beta_start)

    # -- acting ----------------------------------------------------------------------------
    def q_values(self, obs: np.ndarray, members: np.ndarray) -> np.ndarray:
        """Online Q values (N, A) of observations (N, D), row i by member ``members[i]`` (one
        row per member: blocks of one row)."""
        return self.online.q_values(obs, members, block_rows=1)

    def act(self, obs: np.ndarray, members: np.ndarray, explore: bool = False) -> np.ndarray:
        """Each row's action (N,) by its member (one row per member): greedy on its values in
        blocks of one row, or (exploring) with probability epsilon a uniform random one."""
        actions = np.argmax(self.q_values(obs, members), axis=1)
        if explore:
            for row, member in enumerate(members):
                if self._rngs[member].random() < self.epsilon(member):
                    actions[row] = self._rngs[member].integers(self.n_actions)
        return actions

    # -- learning --------------------------------------------------------------------------
    def observe(self, members: np.ndarray, obs: np.ndarray, actions: np.ndarray,
                rewards: np.ndarray, next_obs: np.ndarray, discounts: np.ndarray) -> np.ndarray:
        """Store each row's transition with its member and run the updates that are due (one
        batched update for all members due now); the losses as `update` returns them.

        ``discounts`` are the environment's (dm_env): 0 at a terminal step, 1 when an episode
        is merely truncated, so time limits still bootstrap.
        """
        due = np.zeros(len(self), dtype=bool)
        for row, member in enumerate(members):
            due[member] = self._store(member, obs[row], int(actions[row]), float(rewards[row]),
                                      next_obs[row], float(discounts[row]))
        return self.update(due) if due.any() else np.full(len(self), np.nan)

    def _store(self, member: int, obs: np.ndarray, action: int, reward: float,
               next_obs: np.ndarray, discount: float) -> bool:
        """Store a transition and count the environment step; whether an update is due now."""
        buffer, counters, c = self.buffers[member], self.counters[member], self.config
        buffer.add(obs, action, reward, next_obs, discount)
        counters.env_steps += 1
        return (counters.env_steps >= c.learning_starts
                and counters.env_steps % c.train_frequency == 0
                and len(buffer) >= c.batch_size)

    def update(self, due: np.ndarray) -> np.ndarray:
        """One gradient step of every member where ``due`` (K,) holds, each on a replay batch
        of its own; their weighted losses (K,) (Huber or squared, `DQNConfig.loss`), NaN where it
        does not."""
        c, due = self.config, np.asarray(due, dtype=bool)
        batches = [buffer.sample(c.batch_size, self.beta(i)) if due[i] else None
                   for i, buffer in enumerate(self.buffers)]
        obs, next_obs, actions, rewards, discounts, weights = _stack(batches, c.batch_size,
                                                                     self.obs_dim)
        with torch.no_grad():
            q_target_next = self.target.forward(next_obs)
            q_select_next = self.online.forward(next_obs) if c.double else q_target_next
            targets = double_dqn_targets(q_select_next, q_target_next, rewards, discounts,
                                         c.gamma)
        q_taken = self.online.forward(obs).gather(2, actions.unsqueeze(2)).squeeze(2)
        elementwise = (F.huber_loss(q_taken, targets, reduction="none", delta=c.huber_delta)
                       if c.loss == "huber" else F.mse_loss(q_taken, targets, reduction="none"))
        losses = (weights * elementwise).mean(dim=1)
        for p in self.online.params:
            p.grad = None
        losses.sum().backward()  # member k's parameters get the gradient of its own loss only
        with torch.no_grad():
            self._clip_and_step(due)
            td_errors = (targets - q_taken).numpy()
        for i in np.flatnonzero(due):
            self.buffers[i].update_priorities(batches[i].indices, td_errors[i])
            self.counters[i].updates += 1
            if self.counters[i].updates % c.target_update_interval == 0:
                for p_target, p_online in zip(self.target.params, self.online.params,
                                              strict=True):
                    # tau = 1 gives an exact copy: target * 0 + online * 1.
                    p_target[i] = p_target[i] * (1.0 - c.tau) + p_online[i].detach() * c.tau
        out = np.full(len(self), np.nan)
        out[due] = losses.detach().numpy()[due]
        return out

    def _clip_and_step(self, due: np.ndarray) -> None:
        """Scale each member's gradient to a global norm of at most ``max_grad_norm``
        (`torch.nn.utils.clip_grad_norm_`'s rule, every member's norm in one reduction), then
        one Adam step of the members in ``due``.

        Adam sees member k's online parameters as one flat vector, ``_flat_params[k]``, row k
        of the tensor the stacked weights are views of (`StackedQNetworks.flatten`), so a step
        is a few operations on K tensors whatever the layers, in place; the members not due get
        no gradient, so Adam leaves their weights, moments and step counts exactly as they were.
        """
        grads = torch.cat([p.grad.flatten(1) for p in self.online.params], dim=1)
        scale = (self.config.max_grad_norm / (grads.norm(dim=1) + 1e-6)).clamp(max=1.0)
        grads.mul_(scale[:, None])
        for row, grad, is_due in zip(self._flat_params, grads, due, strict=True):
            row.grad = grad if is_due else None
        self.optimizer.step()

    # -- checkpointing ---------------------------------------------------------------------
    def state_dict(self, member: int, include_buffer: bool = True) -> dict[str, Any]:
        """Member ``member``'s `DQNAgent.state_dict`: everything needed to continue its
        training bit-for-bit (the buffer is optional), as a single agent's."""
        state: dict[str, Any] = {
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "config": asdict(self.configs[member]),
            "online": self.online.state_dict(member),
            "target": self.target.state_dict(member),
            "optimizer": self._optimizer_state(member),
            "counters": asdict(self.counters[member]),
            "rng": self._rngs[member].bit_generator.state,
        }
        if include_buffer:
            state["buffer"] = self.buffers[member].state_dict()
        return state

    def load_state_dict(self, member: int, state: dict[str, Any]) -> None:
        """Restore member ``member`` from a `DQNAgent.state_dict` of the same sizes and config.

        Raises ``ValueError`` naming what differs (sizes, config fields), ``KeyError`` for a
        missing entry, ``RuntimeError`` (from torch) for tensors of the wrong shape.
        """
        for key, mine in (("obs_dim", self.obs_dim), ("n_actions", self.n_actions)):
            if state[key] != mine:
                raise ValueError(f"{key} mismatch: saved {state[key]}, this agent {mine}")
        config = asdict(self.configs[member])
        saved = {**_LATER_FIELDS, **state["config"]}  # a field added later reads as before it
        differing = {k: (v, saved.get(k)) for k, v in config.items()}
        differing = {k: pair for k, pair in differing.items() if pair[0] != pair[1]}
        if differing:
            details = ", ".join(f"{k}: saved {s!r}, here {m!r}" for k, (m, s) in differing.items())
            raise ValueError(f"config mismatch ({details})")
        self.networks[member].load_state_dict(state["online"])
        self.target_networks[member].load_state_dict(state["target"])
        self._load_optimizer_state(member, state["optimizer"])
        self.counters[member] = Counters(**state["counters"])
        self._rngs[member].bit_generator.state = state["rng"]
        if "buffer" in state:
            self.buffers[member].load_state_dict(state["buffer"])

    def _optimizer_state(self, member: int) -> dict[str, Any]:
        """Member ``member``'s Adam state as its own optimizer's ``state_dict`` over its
        network's parameters (numbered from 0 in ``state_dict`` order; tensors copied)."""
        full = self.optimizer.state_dict()
        state = {}
        if member in full["state"]:
            saved = full["state"][member]
            moments = [m.split(self._sizes) for m in (saved["exp_avg"], saved["exp_avg_sq"])]
            state = {j: {"step": saved["step"].clone(),
                         "exp_avg": moments[0][j].view_as(p[0]).clone(),
                         "exp_avg_sq": moments[1][j].view_as(p[0]).clone()}
                     for j, p in enumerate(self.online.params)}
        hyper = {key: value for key, value in full["param_groups"][0].items() if key != "params"}
        params = list(range(len(self._sizes)))
        return {"state": state, "param_groups": [{**hyper, "params": params}]}

    def _load_optimizer_state(self, member: int, saved: dict[str, Any]) -> None:
        """Set member ``member``'s Adam state (step count and moments; none before its first
        update) from its own optimizer's ``state_dict``; the group's hyper-parameters stay."""
        full = self.optimizer.state_dict()
        full["state"].pop(member, None)
        entries = [saved["state"][j] for j in sorted(saved["state"])]
        if entries:
            full["state"][member] = {
                "step": entries[0]["step"].clone(),
                **{key: torch.cat([entry[key].flatten() for entry in entries])
                   for key in ("exp_avg", "exp_avg_sq")}}
        self.optimizer.load_state_dict(full)


def _networks(config: DQNConfig, obs_dim: int, n_actions: int) -> tuple[nn.Module, nn.Module]:
    """A member's online network, initialised from the torch seed ``config.seed`` (leaving the
    global torch RNG as it was), and its target, a copy."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        online = build_q_network(obs_dim, n_actions, config.hidden_sizes, config.dueling)
        target = build_q_network(obs_dim, n_actions, config.hidden_sizes, config.dueling)
    target.load_state_dict(online.state_dict())
    return online, target


def _buffer(config: DQNConfig, obs_dim: int,
            rng: np.random.Generator) -> PrioritizedReplayBuffer | UniformReplayBuffer:
    """The replay buffer ``config`` asks for, sampling with ``rng``."""
    if config.prioritized:
        return PrioritizedReplayBuffer(config.buffer_capacity, obs_dim, config.per_alpha,
                                       config.per_eps, rng=rng)
    return UniformReplayBuffer(config.buffer_capacity, obs_dim, rng=rng)


def _stack(batches: list, batch_size: int, obs_dim: int) -> tuple[torch.Tensor, ...]:
    """The members' replay batches as (K, B, ...) tensors; zeros for members not sampled."""
    def column(name: str, shape: tuple[int, ...], dtype) -> torch.Tensor:
        rows = [np.zeros(shape, dtype=dtype) if b is None else getattr(b, name)
                for b in batches]
        return torch.from_numpy(rows[0][None] if len(rows) == 1 else np.stack(rows))

    obs_shape = (batch_size, obs_dim)
    return (column("obs", obs_shape, np.float32), column("next_obs", obs_shape, np.float32),
            column("actions", (batch_size,), np.int64),
            column("rewards", (batch_size,), np.float32),
            column("discounts", (batch_size,), np.float32),
            column("weights", (batch_size,), np.float32))


class DQNAgent:
    """Epsilon-greedy double-DQN learner over flat float32 observations and discrete actions:
    a `DQNGroup` of one (``DQNAgent(obs_dim, n_actions, config)``), or member ``member`` of a
    group (`member_of`), seen as one agent. Everything it holds is its group's."""

    group: DQNGroup
    member: int

    def __init__(self, obs_dim: int, n_actions: int, config: DQNConfig | None = None) -> None:
        self._bind(DQNGroup(obs_dim, n_actions, [config or DQNConfig()]), 0)

    @classmethod
    def member_of(cls, group: DQNGroup, member: int) -> DQNAgent:
        """Member ``member`` of ``group`` as an agent."""
        agent = cls.__new__(cls)
        agent._bind(group, member)
        return agent

    def _bind(self, group: DQNGroup, member: int) -> None:
        self.group, self.member = group, member
        self._index = np.array([member])

    @property
    def obs_dim(self) -> int:
        return self.group.obs_dim

    @property
    def n_actions(self) -> int:
        return self.group.n_actions

    @property
    def config(self) -> DQNConfig:
        return self.group.configs[self.member]

    @property
    def buffer(self) -> PrioritizedReplayBuffer | UniformReplayBuffer:
        """Its replay buffer."""
        return self.group.buffers[self.member]

    @property
    def counters(self) -> Counters:
        return self.group.counters[self.member]

    @property
    def online(self) -> nn.Module:
        """Its online network (its parameters are the group's stacked weights)."""
        return self.group.networks[self.member]

    @property
    def target(self) -> nn.Module:
        """Its target network (its parameters are the group's stacked weights)."""
        return self.group.target_networks[self.member]

    @property
    def epsilon(self) -> float:
        """Exploration rate, linear in environment steps."""
        return self.group.epsilon(self.member)

    @property
    def beta(self) -> float:
        """Importance-sampling exponent, linear in environment steps from beta_start to 1."""
        return self.group.beta(self.member)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Online Q values of one observation (D,) -> (A,) or a batch (E, D) -> (E, A), in
        blocks of `FORWARD_ROWS` rows (a row's values do not depend on the others)."""
        obs = np.asarray(obs, dtype=np.float32)
        rows = obs.reshape(1, -1) if obs.ndim == 1 else obs
        values = self.group.online.q_values(rows, np.full(len(rows), self.member), FORWARD_ROWS)
        return values[0] if obs.ndim == 1 else values

    def act(self, obs: np.ndarray, explore: bool = False) -> int:
        """Its group's action for one observation (D,): greedy, or with probability epsilon
        (when exploring) a uniform random one."""
        obs = np.asarray(obs, dtype=np.float32).reshape(1, -1)
        return int(self.group.act(obs, self._index, explore)[0])

    def observe(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, discount: float
    ) -> float | None:
        """Store a transition and, when the schedule says so, train; returns the loss if it did
        (`DQNGroup.observe` of one row)."""
        losses = self.group.observe(self._index, np.asarray(obs)[None], np.array([action]),
                                    np.array([reward]), np.asarray(next_obs)[None],
                                    np.array([discount]))
        loss = losses[self.member]
        return None if np.isnan(loss) else float(loss)

    def update(self) -> float:
        """One gradient step on a replay batch; returns the weighted loss."""
        due = np.zeros(len(self.group), dtype=bool)
        due[self.member] = True
        return float(self.group.update(due)[self.member])

    def state_dict(self, include_buffer: bool = True) -> dict[str, Any]:
        """Everything needed to continue training bit-for-bit (the buffer is optional).

        The agent draws no torch random numbers after initialisation, so the torch RNG is not
        part of its state; training loops that use torch randomness save it themselves.
        """
        return self.group.state_dict(self.member, include_buffer)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a ``state_dict`` (`DQNGroup.load_state_dict`, errors as that raises)."""
        self.group.load_state_dict(self.member, state)
