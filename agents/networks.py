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
        return dueling_q(self.value(features), self.advantage(features))


def dueling_q(value: torch.Tensor, advantage: torch.Tensor) -> torch.Tensor:
    """``Q = V + A - mean_a A`` over the last axis."""
    return value + advantage - advantage.mean(dim=-1, keepdim=True)


def build_q_network(
    obs_dim: int, n_actions: int, hidden: Sequence[int], dueling: bool
) -> nn.Module:
    """The network a ``DQNConfig`` describes; also used to rebuild saved policies."""
    if dueling:
        return DuelingQNetwork(obs_dim, n_actions, hidden)
    return mlp_q_network(obs_dim, n_actions, hidden)


class StackedQNetworks:
    """K Q-networks of one architecture as stacked parameters, evaluated as one computation.

    Parameter ``name`` of network k is ``params[j][k]`` (``names[j] == name``), in the layout of
    the network's own ``state_dict``, so a network's weights go in and out unchanged. A forward
    pass multiplies each network's rows by its own weights in one batched matrix product
    (``baddbmm``): a row's values depend on its network and on the shape of its block only,
    never on the other networks or their rows.
    """

    def __init__(self, networks: Sequence[nn.Module]) -> None:
        if not networks:
            raise ValueError("need at least one network to stack")
        self.template = networks[0]
        self.names = [name for name, _ in self.template.named_parameters()]
        self.params = [
            torch.stack([dict(net.named_parameters())[name].detach() for net in networks])
            for name in self.names
        ]

    def __len__(self) -> int:
        return len(self.params[0])

    def forward(self, obs: torch.Tensor, members: torch.Tensor | None = None) -> torch.Tensor:
        """Q values (N, B, A) of ``obs`` (N, B, D): block n through network ``members[n]``
        (default: block k through network k, N = K)."""
        params = self.params if members is None else [p[members] for p in self.params]
        return _stacked_forward(self.template, "", dict(zip(self.names, params, strict=True)),
                                obs)

    def q_values(self, obs: np.ndarray, members: np.ndarray) -> np.ndarray:
        """Q values (N, A) of observations (N, D), row i scored by network ``members[i]``, in
        `FORWARD_ROWS`-row blocks per network (as `q_values`), without gradients."""
        obs = np.asarray(obs, dtype=np.float32)
        members = np.asarray(members, dtype=np.int64)
        block_rows, block_member, blocks = [], [], []
        for member in np.unique(members):
            rows = np.flatnonzero(members == member)
            for start in range(0, len(rows), FORWARD_ROWS):
                part = rows[start:start + FORWARD_ROWS]
                block = np.zeros((FORWARD_ROWS, obs.shape[1]), dtype=np.float32)
                block[: len(part)] = obs[part]
                block_rows.append(part)
                block_member.append(member)
                blocks.append(block)
        values = np.zeros((len(obs), 0), dtype=np.float32)
        if blocks:
            with torch.no_grad():
                out = self.forward(torch.from_numpy(np.stack(blocks)),
                                   torch.as_tensor(block_member)).numpy()
            values = np.zeros((len(obs), out.shape[2]), dtype=np.float32)
            for rows, block in zip(block_rows, out, strict=True):
                values[rows] = block[: len(rows)]
        return values

    def state_dict(self, member: int) -> dict[str, torch.Tensor]:
        """Network ``member``'s ``state_dict`` (copies)."""
        return {name: p[member].detach().clone() for name, p in zip(self.names, self.params,
                                                                    strict=True)}

    def load_state_dict(self, member: int, state: dict[str, torch.Tensor]) -> None:
        """Set network ``member``'s parameters from a ``state_dict`` of the template's shape."""
        with torch.no_grad():
            for name, p in zip(self.names, self.params, strict=True):
                p[member] = state[name]


def _stacked_forward(module: nn.Module, prefix: str, params: dict[str, torch.Tensor],
                     x: torch.Tensor) -> torch.Tensor:
    """``module``'s forward pass with stacked parameters ``params`` (by ``state_dict`` name)."""
    if isinstance(module, nn.Linear):
        weight, bias = params[prefix + "weight"], params[prefix + "bias"]
        return torch.baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))
    if isinstance(module, nn.ReLU):
        return torch.relu(x)
    if isinstance(module, nn.Sequential):
        for name, child in module.named_children():
            x = _stacked_forward(child, f"{prefix}{name}.", params, x)
        return x
    if isinstance(module, DuelingQNetwork):
        features = _stacked_forward(module.trunk, prefix + "trunk.", params, x)
        return dueling_q(_stacked_forward(module.value, prefix + "value.", params, features),
                         _stacked_forward(module.advantage, prefix + "advantage.", params,
                                          features))
    raise TypeError(f"cannot stack a {type(module).__name__}: only Linear, ReLU, Sequential "
                    "and DuelingQNetwork layers")
