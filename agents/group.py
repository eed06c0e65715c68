"""K PER-DDQN learners (the training seeds of one method) trained as one batched computation.

A network this small costs per-operation overhead, not arithmetic, so K updates cost little
more than one when they are one computation: the K online and target networks are
`StackedQNetworks`, one forward/backward pass serves all of them, and Adam and the gradient
clip act on the stacked parameters network by network. Everything else stays each learner's
own: a `DQNAgent` per member holds its config, exploration generator, replay buffer and
counters, and keeps its schedule (epsilon, beta, learning starts, one update per
``train_frequency`` of *its* steps, its target copies).

Member k's run is a function of its own seed: its rows of every batched product are computed
from its own weights and data only, and members that are not due for an update are masked out
of it, not left out (the computation keeps its shape), so which other members share the group
does not change its bits. Against a `DQNAgent` alone the arithmetic is the same but rounds
differently (batched products, per-network norms, Adam with per-network step sizes).

`agent(k)` writes member k's weights, target and Adam moments into its `DQNAgent`, whose
``state_dict`` is then exactly a single agent's: a member's checkpoint resumes as a group
member or alone.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.config import DQNConfig
from agents.dqn import DQNAgent, double_dqn_targets
from agents.networks import StackedQNetworks, build_q_network
from agents.policy import View

_BETAS = (0.9, 0.999)
_ADAM_EPS = 1e-8
"""torch.optim.Adam's defaults, which `DQNAgent` uses."""


class DQNGroup:
    """Epsilon-greedy double-DQN learners, one per config, stepped and updated together.

    The configs must agree on everything but ``seed`` (one architecture, one schedule).
    """

    def __init__(self, obs_dim: int, n_actions: int, configs: Sequence[DQNConfig]) -> None:
        if not configs:
            raise ValueError("a group needs at least one member")
        if len({dataclasses.replace(c, seed=0) for c in configs}) != 1:
            raise ValueError("a group's configs may differ only in their seed")
        self.members = [DQNAgent(obs_dim, n_actions, c) for c in configs]
        self.config = configs[0]
        self.obs_dim, self.n_actions = obs_dim, n_actions
        self.online = StackedQNetworks([m.online for m in self.members])
        self.target = StackedQNetworks([m.target for m in self.members])
        for p in self.online.params:
            p.requires_grad_(True)
        self._exp_avg = [torch.zeros_like(p) for p in self.online.params]
        self._exp_avg_sq = [torch.zeros_like(p) for p in self.online.params]
        self._adam_steps = np.zeros(len(configs), dtype=np.int64)

    def __len__(self) -> int:
        return len(self.members)

    # -- acting ----------------------------------------------------------------------------
    def q_values(self, obs: np.ndarray, members: np.ndarray) -> np.ndarray:
        """Online Q values (N, A) of observations (N, D), row i by member ``members[i]`` (one
        row per member: blocks of one row)."""
        return self.online.q_values(obs, members, block_rows=1)

    def act(self, obs: np.ndarray, members: np.ndarray, explore: bool = False) -> np.ndarray:
        """Each row's action (N,) by its member (one row per member): `DQNAgent.act` of that
        member, its greedy values in blocks of one row."""
        greedy = np.argmax(self.q_values(obs, members), axis=1)
        actions = greedy.copy()
        if explore:
            for row, member in enumerate(members):
                random = self.members[member].random_action()
                if random is not None:
                    actions[row] = random
        return actions

    def epsilon(self, member: int) -> float:
        """Member ``member``'s exploration rate now."""
        return self.members[member].epsilon

    # -- learning --------------------------------------------------------------------------
    def observe(self, members: np.ndarray, obs: np.ndarray, actions: np.ndarray,
                rewards: np.ndarray, next_obs: np.ndarray, discounts: np.ndarray) -> None:
        """Store each row's transition with its member and run the updates that are due (one
        batched update for all members due now)."""
        due = np.zeros(len(self.members), dtype=bool)
        for row, member in enumerate(members):
            due[member] = self.members[member].store(
                obs[row], int(actions[row]), float(rewards[row]), next_obs[row],
                float(discounts[row]))
        if due.any():
            self.update(due)

    def update(self, due: np.ndarray) -> np.ndarray:
        """One gradient step of every member where ``due`` (K,) holds; their weighted Huber
        losses (K,), NaN where it does not."""
        c, k = self.config, len(self.members)
        batches = [m.buffer.sample(c.batch_size, m.beta) if due[i] else None
                   for i, m in enumerate(self.members)]
        obs, next_obs, actions, rewards, discounts, weights = _stack(batches, c.batch_size,
                                                                     self.obs_dim)
        mask = torch.from_numpy(due)
        with torch.no_grad():
            q_target_next = self.target.forward(next_obs)
            q_select_next = self.online.forward(next_obs) if c.double else q_target_next
            targets = double_dqn_targets(q_select_next, q_target_next, rewards, discounts,
                                         c.gamma)
        q_taken = self.online.forward(obs).gather(2, actions.unsqueeze(2)).squeeze(2)
        elementwise = F.huber_loss(q_taken, targets, reduction="none", delta=c.huber_delta)
        losses = (weights * elementwise).mean(dim=1)
        for p in self.online.params:
            p.grad = None
        losses.sum().backward()  # member k's parameters get the gradient of its own loss only
        with torch.no_grad():
            self._clip_and_step(mask, due)
            td_errors = (targets - q_taken).numpy()
        for i in np.flatnonzero(due):
            member = self.members[i]
            member.buffer.update_priorities(batches[i].indices, td_errors[i])
            member.counters.updates += 1
            if member.counters.updates % c.target_update_interval == 0:
                for p_target, p_online in zip(self.target.params, self.online.params,
                                              strict=True):
                    # tau = 1 gives an exact copy: target * 0 + online * 1.
                    p_target[i] = p_target[i] * (1.0 - c.tau) + p_online[i].detach() * c.tau
        out = np.full(k, np.nan)
        out[due] = losses.detach().numpy()[due]
        return out

    def _clip_and_step(self, mask: torch.Tensor, due: np.ndarray) -> None:
        """Clip each member's gradient to ``max_grad_norm`` (its own global norm), then an Adam
        step (torch's arithmetic, per-member step counts) of the members in ``mask``, the
        others left exactly as they were."""
        c, params = self.config, self.online.params
        grads = [p.grad for p in params]
        norms = torch.cat([g.flatten(1) for g in grads], dim=1).norm(dim=1)
        scale = (c.max_grad_norm / (norms + 1e-6)).clamp(max=1.0)
        self._adam_steps[due] += 1
        steps = np.maximum(self._adam_steps, 1).astype(np.float64)
        step_size = torch.from_numpy(c.learning_rate / (1.0 - _BETAS[0] ** steps)).float()
        correction2 = torch.from_numpy(np.sqrt(1.0 - _BETAS[1] ** steps)).float()
        shapes = [(-1,) + (1,) * (p.dim() - 1) for p in params]
        grads = torch._foreach_mul(grads, [scale.view(shape) for shape in shapes])
        if due.all():
            m, v, out = self._exp_avg, self._exp_avg_sq, params
        else:  # the same arithmetic on copies, then kept only where ``mask`` holds
            m, v = [t.clone() for t in self._exp_avg], [t.clone() for t in self._exp_avg_sq]
            out = [p.detach().clone() for p in params]
        torch._foreach_lerp_(m, grads, 1.0 - _BETAS[0])
        torch._foreach_mul_(v, _BETAS[1])
        torch._foreach_addcmul_(v, grads, grads, value=1.0 - _BETAS[1])
        denom = torch._foreach_sqrt(v)
        torch._foreach_div_(denom, [correction2.view(shape) for shape in shapes])
        torch._foreach_add_(denom, _ADAM_EPS)
        steps_taken = torch._foreach_mul(m, [step_size.view(shape) for shape in shapes])
        torch._foreach_div_(steps_taken, denom)
        torch._foreach_sub_(out, steps_taken)
        if out is not params:
            for j, shape in enumerate(shapes):
                keep = mask.view(shape)
                self._exp_avg[j].copy_(torch.where(keep, m[j], self._exp_avg[j]))
                self._exp_avg_sq[j].copy_(torch.where(keep, v[j], self._exp_avg_sq[j]))
                params[j].copy_(torch.where(keep, out[j], params[j]))

    # -- one member as a DQNAgent ----------------------------------------------------------
    def agent(self, member: int) -> DQNAgent:
        """Member ``member`` as a `DQNAgent` holding its current weights, target and Adam
        state (its ``state_dict`` is a single agent's)."""
        agent = self.members[member]
        agent.online.load_state_dict(self.online.state_dict(member))
        agent.target.load_state_dict(self.target.state_dict(member))
        state = {} if self._adam_steps[member] == 0 else {
            j: {"step": torch.tensor(float(self._adam_steps[member])),
                "exp_avg": m[member].clone(), "exp_avg_sq": v[member].clone()}
            for j, (m, v) in enumerate(zip(self._exp_avg, self._exp_avg_sq, strict=True))
        }
        groups = agent.optimizer.state_dict()["param_groups"]
        agent.optimizer.load_state_dict({"state": state, "param_groups": groups})
        return agent

    def state_dict(self, member: int) -> dict[str, Any]:
        """Member ``member``'s `DQNAgent.state_dict`."""
        return self.agent(member).state_dict()

    def load_state_dict(self, member: int, state: dict[str, Any]) -> None:
        """Restore member ``member`` from a `DQNAgent.state_dict` (errors as that raises)."""
        agent = self.members[member]
        agent.load_state_dict(state)
        self.online.load_state_dict(member, agent.online.state_dict())
        self.target.load_state_dict(member, agent.target.state_dict())
        saved = agent.optimizer.state_dict()["state"]
        for j, (m, v) in enumerate(zip(self._exp_avg, self._exp_avg_sq, strict=True)):
            m[member] = saved[j]["exp_avg"] if saved else 0.0
            v[member] = saved[j]["exp_avg_sq"] if saved else 0.0
        self._adam_steps[member] = int(saved[0]["step"]) if saved else 0


def _stack(batches: list, batch_size: int, obs_dim: int) -> tuple[torch.Tensor, ...]:
    """The members' replay batches as (K, B, ...) tensors; zeros for members not sampled."""
    def column(name: str, shape: tuple[int, ...], dtype) -> torch.Tensor:
        blank = np.zeros(shape, dtype=dtype)
        return torch.from_numpy(np.stack([blank if b is None else getattr(b, name)
                                          for b in batches]))

    obs_shape = (batch_size, obs_dim)
    return (column("obs", obs_shape, np.float32), column("next_obs", obs_shape, np.float32),
            column("actions", (batch_size,), np.int64),
            column("rewards", (batch_size,), np.float32),
            column("discounts", (batch_size,), np.float32),
            column("weights", (batch_size,), np.float32))


class ViewActor:
    """A group's members see their observations through one view (a `GroupActor` whose
    learners' actions are the environments')."""

    def __init__(self, view: View) -> None:
        self.view = view

    def inputs(self, observations: Any, members: np.ndarray) -> tuple[np.ndarray, None]:
        return self.view.batch(observations), None

    def start_slots(self, members: np.ndarray) -> None:
        """No state per member."""

    def held(self, actions: np.ndarray, members: np.ndarray) -> np.ndarray:
        """Every action is executed as chosen."""
        return actions


class StackedGreedy:
    """Greedy policies of several Q-networks over one view: observation row i acts with network
    ``members[i]`` (a validation of several networks in one batch of episodes)."""

    def __init__(self, networks: StackedQNetworks, view: View) -> None:
        self.networks, self.view = networks, view

    def act_batch(self, observations: Any, members: np.ndarray) -> np.ndarray:
        return np.argmax(self.networks.q_values(self.view.batch(observations), members), axis=1)

    def reset(self) -> None:
        """Stateless: nothing to reset."""


def stack_weights(weights: Sequence[dict[str, torch.Tensor]], obs_dim: int, n_actions: int,
                  config: DQNConfig) -> StackedQNetworks:
    """Networks of ``config``'s architecture holding ``weights`` (``state_dict``s), stacked."""
    networks = []
    for state in weights:
        network = build_q_network(obs_dim, n_actions, config.hidden_sizes, config.dueling)
        network.load_state_dict(state)
        networks.append(network)
    return StackedQNetworks(networks)
