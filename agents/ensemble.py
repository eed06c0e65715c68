"""A hierarchical agent: a main DQN whose actions are "follow sub-agent k".

At every step the main agent looks at its own view of the observation and picks one of several
frozen sub-agents (each trained for one objective); the executed action is that sub-agent's
greedy action on *its* view. `EnsembleAgent.choose` returns the pair, so callers can see
which sub-agent acted. The main agent learns from transitions
``(main_obs, k, reward, next_main_obs)``; the sub-agents stay frozen.

Training with ``agents.training.train``::

    train(env, ensemble.main, episodes, flatten=ensemble.main_view, act=ensemble.explore_act,
          ...)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.dqn import DQNAgent
from agents.policy import QFunction, View


class EnsembleAgent:
    """Main DQN selecting which frozen sub-agent to follow at each step."""

    def __init__(
        self,
        main: DQNAgent,
        sub_agents: Sequence[QFunction],
        sub_views: Sequence[View],
        main_view: View,
    ) -> None:
        if not len(sub_agents) == len(sub_views) == main.n_actions:
            raise ValueError(
                f"need one view per sub-agent and main.n_actions == number of sub-agents; got "
                f"{len(sub_agents)} sub-agents, {len(sub_views)} views, "
                f"main.n_actions={main.n_actions}"
            )
        self.main = main
        self.sub_agents = list(sub_agents)
        self.sub_views = list(sub_views)
        self.main_view = main_view

    def choose(self, observation: Any, explore: bool = False) -> tuple[int, int]:
        """``(action, k)``: sub-agent k chosen by the main agent and k's greedy action."""
        k = self.main.act(self.main_view(observation), explore=explore)
        q = self.sub_agents[k].q_values(self.sub_views[k](observation))
        return int(np.argmax(q)), k

    def choose_batch(self, observations: Any) -> tuple[np.ndarray, np.ndarray]:
        """`choose` (greedy) of a batch: actions (E,) and chosen sub-agents (E,). Every
        sub-agent scores every row; row i is `choose` of observation i."""
        k = np.argmax(self.main.q_values(self.main_view.batch(observations)), axis=1)
        actions = np.zeros(len(k), dtype=np.int64)
        for j, (agent, view) in enumerate(zip(self.sub_agents, self.sub_views, strict=True)):
            rows = k == j
            if rows.any():
                actions[rows] = np.argmax(agent.q_values(view.batch(observations)), axis=1)[rows]
        return actions, k

    def act(self, observation: Any) -> int:
        """The greedy main agent's choice, executed: the chosen sub-agent's greedy action."""
        return self.choose(observation)[0]

    def act_batch(self, observations: Any) -> np.ndarray:
        """`act` of a batch of observations: actions (E,)."""
        return self.choose_batch(observations)[0]

    def explore_act(self, observation: Any) -> tuple[int, int]:
        """Epsilon-greedy step for training: ``(env_action, k)``, k being what the main learns."""
        return self.choose(observation, explore=True)

    def reset(self) -> None:
        """Stateless between episodes."""
