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
        template = networks[0]
        self.names = [name for name, _ in template.named_parameters()]
        self.params = [
            torch.stack([dict(net.named_parameters())[name].detach() for net in networks])
            for name in self.names
        ]
        index = {name: j for j, name in enumerate(self.names)}
        self._program = _stacked_program(template, "", index)

    def __len__(self) -> int:
        return self.params[0].shape[0]

    def forward(self, obs: torch.Tensor, members: torch.Tensor | None = None) -> torch.Tensor:
        """Q values (N, B, A) of ``obs`` (N, B, D): block n through network ``members[n]``
        (default: block k through network k, N = K)."""
        params = self.params if members is None else [p[members] for p in self.params]
        return _run(self._program, params, obs)

    def q_values(self, obs: np.ndarray, members: np.ndarray,
                 block_rows: int = FORWARD_ROWS) -> np.ndarray:
        """Q values (N, A) of observations (N, D), row i scored by network ``members[i]``, in
        blocks of ``block_rows`` rows per network (as `q_values`), without gradients. A row's
        values depend on its network and ``block_rows`` only; a batch with one row per
        network is cheapest with ``block_rows=1``."""
        obs = np.asarray(obs, dtype=np.float32)
        members = np.asarray(members, dtype=np.int64)
        if block_rows == 1 and len(members) == len(self) and np.array_equal(
                members, np.arange(len(self))):  # row k is network k's: one block each
            with torch.no_grad():
                return self.forward(torch.from_numpy(obs[:, None, :])).numpy()[:, 0]
        order = np.argsort(members, kind="stable")
        sorted_members = members[order]
        position = np.arange(len(order)) - np.searchsorted(sorted_members, sorted_members)
        keys, block = np.unique(sorted_members * (len(obs) + 1) + position // block_rows,
                                return_inverse=True)
        block_member = keys // (len(obs) + 1)
        row = position % block_rows
        blocks = np.zeros((len(keys), block_rows, obs.shape[1]), dtype=np.float32)
        blocks[block, row] = obs[order]
        # One block per network, in order: the stacked parameters as they are, no gather.
        every = len(keys) == len(self) and np.array_equal(block_member, np.arange(len(self)))
        with torch.no_grad():
            out = self.forward(torch.from_numpy(blocks),
                               None if every else torch.from_numpy(block_member)).numpy()
        values = np.empty((len(obs), out.shape[2]), dtype=np.float32)
        values[order] = out[block, row]
        return values

    def state_dict(self, member: int) -> dict[str, torch.Tensor]:
        """Network ``member``'s ``state_dict`` (copies)."""
        return {name: p[member].detach().clone() for name, p in zip(self.names, self.params,
                                                                    strict=True)}

    def flatten(self) -> torch.Tensor:
        """Move the stacked weights into one (K, P) tensor, network k's parameters in row k in
        ``params`` order, and make each ``params[j]`` a view of its columns; returns the
        tensor. An optimiser of its rows then steps the stacked weights in place."""
        flat = torch.cat([p.detach().flatten(1) for p in self.params], dim=1)
        parts = flat.split([p[0].numel() for p in self.params], dim=1)
        self.params = [part.view_as(p).requires_grad_(p.requires_grad)
                       for p, part in zip(self.params, parts, strict=True)]
        return flat

    def bind(self, network: nn.Module, member: int) -> None:
        """Make ``network``'s parameters (it has the template's architecture) views of network
        ``member``'s stacked rows, keeping their ``requires_grad``: the module then reads and
        writes this stack's weights, and an optimiser of its parameters steps them."""
        for name, p in zip(self.names, self.params, strict=True):
            owner, _, leaf = name.rpartition(".")
            module = network.get_submodule(owner)
            grad = getattr(module, leaf).requires_grad
            setattr(module, leaf, nn.Parameter(p.detach()[member], requires_grad=grad))

    def load_state_dict(self, member: int, state: dict[str, torch.Tensor]) -> None:
        """Set network ``member``'s parameters from a ``state_dict`` of the template's shape."""
        with torch.no_grad():
            for name, p in zip(self.names, self.params, strict=True):
                p[member] = state[name]


def _stacked_program(module: nn.Module, prefix: str, index: dict[str, int]) -> list[tuple]:
    """``module``'s forward pass as steps over stacked parameters (by position in ``index``):
    ``("linear", weight, bias)``, ``("relu",)``, ``("dueling", trunk steps, value weight,
    value bias, advantage weight, advantage bias)``."""
    if isinstance(module, nn.Linear):
        return [("linear", index[prefix + "weight"], index[prefix + "bias"])]
    if isinstance(module, nn.ReLU):
        return [("relu",)]
    if isinstance(module, nn.Sequential):
        return [step for name, child in module.named_children()
                for step in _stacked_program(child, f"{prefix}{name}.", index)]
    if isinstance(module, DuelingQNetwork):
        return [("dueling", _stacked_program(module.trunk, prefix + "trunk.", index),
                 *(index[f"{prefix}{head}.{part}"] for head in ("value", "advantage")
                   for part in ("weight", "bias")))]
    raise TypeError(f"cannot stack a {type(module).__name__}: only Linear, ReLU, Sequential "
                    "and DuelingQNetwork layers")


def _run(program: list[tuple], params: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    for step in program:
        if step[0] == "linear":
            x = torch.baddbmm(params[step[2]].unsqueeze(1), x, params[step[1]].transpose(1, 2))
        elif step[0] == "relu":
            x = torch.relu(x)
        else:  # both heads as one product: a one-column product rounds by the batch's shape
            features = _run(step[1], params, x)
            weight = torch.cat([params[step[2]], params[step[4]]], dim=1)
            bias = torch.cat([params[step[3]], params[step[5]]], dim=1)
            heads = torch.baddbmm(bias.unsqueeze(1), features, weight.transpose(1, 2))
            x = dueling_q(heads[..., :1], heads[..., 1:])
    return x
