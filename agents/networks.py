"""Q-networks: a plain ReLU MLP and a dueling MLP (Wang et al. 2016), and acting with them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

FORWARD_ROWS = 64
"""Rows of every forward pass that acts (padded with zeros). A GEMM's rows come out the same
bits whatever else is in a block of the same shape, but not across block shapes (a single row
takes a different kernel); fixed blocks make an observation's Q values, and so its greedy
action, independent of how many others are scored with it."""


def q_values(network: nn.Module, obs: np.ndarray) -> np.ndarray:
    """``network``'s Q values of one observation (D,) -> (A,), or of a batch (E, D) -> (E, A),
    computed in blocks of `FORWARD_ROWS` rows without gradients."""
    obs = np.asarray(obs, dtype=np.float32)
    rows = obs.reshape(1, -1) if obs.ndim == 1 else obs
    out = []
    with torch.no_grad():
        for start in range(0, len(rows), FORWARD_ROWS):
            block = np.zeros((FORWARD_ROWS, rows.shape[1]), dtype=np.float32)
            part = rows[start:start + FORWARD_ROWS]
            block[: len(part)] = part
            out.append(network(torch.from_numpy(block)).numpy()[: len(part)])
    values = np.concatenate(out) if out else np.zeros((0, 0), dtype=np.float32)
    return values[0] if obs.ndim == 1 else values


def _relu_mlp(sizes: Sequence[int]) -> list[nn.Module]:
    """Linear + ReLU for every consecutive pair in ``sizes``."""
    layers: list[nn.Module] = []
    for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(n_in, n_out), nn.ReLU()]
    return layers


def mlp_q_network(obs_dim: int, n_actions: int, hidden: Sequence[int]) -> nn.Sequential:
    """``obs -> Q(obs, .)``: ReLU hidden layers of the given widths, then a linear output."""
    sizes = [obs_dim, *hidden]
    return nn.Sequential(*_relu_mlp(sizes), nn.Linear(sizes[-1], n_actions))


class DuelingQNetwork(nn.Module):
    """Shared ReLU trunk, then value and advantage heads: ``Q = V + A - mean_a A``.

    Subtracting the mean advantage makes the V/A split identifiable (Wang et al. 2016, eq. 9).
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int]) -> None:
        super().__init__()
        if not hidden:
            raise ValueError("a dueling network needs at least one hidden layer")
        self.trunk = nn.Sequential(*_relu_mlp([obs_dim, *hidden]))
        self.value = nn.Linear(hidden[-1], 1)
        self.advantage = nn.Linear(hidden[-1], n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        features = self.trunk(obs)
        advantage = self.advantage(features)
        return self.value(features) + advantage - advantage.mean(dim=-1, keepdim=True)


def build_q_network(
    obs_dim: int, n_actions: int, hidden: Sequence[int], dueling: bool
) -> nn.Module:
    """The network a ``DQNConfig`` describes; also used to rebuild saved policies."""
    if dueling:
        return DuelingQNetwork(obs_dim, n_actions, hidden)
    return mlp_q_network(obs_dim, n_actions, hidden)
