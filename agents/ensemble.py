"""The paper's main agent: a DQN whose actions are "follow sub-agent k".

At every step the main agent looks at its own view of the observation and picks a sub-agent
(e.g. collision avoidance "CA" or target approach "TA"); the executed action is that
sub-agent's greedy action on *its* view. The main agent learns from transitions
``(main_obs, k, reward, next_main_obs)``; the sub-agents stay frozen.

Training with ``agents.training.train``::

    train(env, ensemble.main, episodes, flatten=ensemble.main_view, act=ensemble.explore_act,
          on_episode_start=ensemble.reset, ...)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from agents.dqn import DQNAgent
from agents.policy import QFunction


class EnsembleAgent:
    """Main DQN selecting which frozen sub-agent to follow at each step."""

    def __init__(
        self,
        main: DQNAgent,
        sub_agents: Sequence[QFunction],
        sub_views: Sequence[Callable[[Any], np.ndarray]],
        main_view: Callable[[Any], np.ndarray],
        names: Sequence[str] = ("CA", "TA"),
    ) -> None:
        if not len(sub_agents) == len(sub_views) == len(names) == main.n_actions:
            raise ValueError(
                f"need one view and one name per sub-agent and main.n_actions == number of "
                f"sub-agents; got {len(sub_agents)} sub-agents, {len(sub_views)} views, "
                f"{len(names)} names, main.n_actions={main.n_actions}"
            )
        self.main = main
        self.sub_agents = list(sub_agents)
        self.sub_views = list(sub_views)
        self.main_view = main_view
        self.names = tuple(names)
        self.choices: list[int] = []
        self.last_choice: int | None = None

    def act(self, observation: Any, explore: bool = False) -> int:
        """Choose sub-agent k with the main agent, record k, return k's greedy action."""
        k = self.main.act(self.main_view(observation), explore=explore)
        self.choices.append(k)
        self.last_choice = k
        q = self.sub_agents[k].q_values(self.sub_views[k](observation))
        return int(np.argmax(q))

    def explore_act(self, observation: Any) -> tuple[int, int]:
        """Epsilon-greedy step for training: ``(env_action, k)``, k being what the main learns."""
        env_action = self.act(observation, explore=True)
        return env_action, self.choices[-1]

    def reset(self) -> None:
        """Forget the recorded choices (call at the start of each episode)."""
        self.choices.clear()
        self.last_choice = None

    def choice_names(self) -> list[str]:
        """The recorded choices as sub-agent names, e.g. ``["CA", "TA", "TA"]``."""
        return [self.names[k] for k in self.choices]
