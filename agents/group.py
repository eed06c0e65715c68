"""What a group of learners (`agents.dqn.DQNGroup`, re-exported here) acts and validates with:
the view its members see observations through, and greedy policies over stacked networks."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from agents.config import DQNConfig
from agents.dqn import DQNGroup
from agents.networks import StackedQNetworks, build_q_network
from agents.policy import GreedyQPolicy, View

__all__ = ["DQNGroup", "StackedGreedy", "ViewActor", "stack_weights"]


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


class StackedGreedy(GreedyQPolicy):
    """`GreedyQPolicy` over stacked networks (`StackedQNetworks`): in
    ``act_batch(observations, members)`` observation row i acts with network ``members[i]`` (a
    validation of several networks in one batch of episodes)."""


def stack_weights(weights: Sequence[dict[str, torch.Tensor]], obs_dim: int, n_actions: int,
                  config: DQNConfig) -> StackedQNetworks:
    """Networks of ``config``'s architecture holding ``weights`` (``state_dict``s), stacked."""
    networks = []
    for state in weights:
        network = build_q_network(obs_dim, n_actions, config.hidden_sizes, config.dueling)
        network.load_state_dict(state)
        networks.append(network)
    return StackedQNetworks(networks)
