"""Voting baselines: combine sub-agents' Q vectors into one score per action.

Each rule returns the summed scores; ``VotingPolicy`` executes their argmax, and ``np.argmax``
breaks ties towards the lowest action index. Scores compare floats exactly: Q values that
differ in the last bit are not ties.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from agents.policy import QFunction

VoteRule = Callable[[Sequence[np.ndarray]], np.ndarray]


def linear_vote(q_list: Sequence[np.ndarray]) -> np.ndarray:
    """Sum of each Q vector min-max normalised to [0, 1].

    A constant Q vector (no preference) normalises to all zeros, so it adds nothing instead of
    dividing by zero.
    """
    total = np.zeros_like(np.asarray(q_list[0], dtype=np.float64))
    for q in q_list:
        q = np.asarray(q, dtype=np.float64)
        spread = q.max() - q.min()
        if spread > 0:
            total += (q - q.min()) / spread
    return total


def average_ranks(q: np.ndarray) -> np.ndarray:
    """Rank 0 for the smallest value ... n-1 for the largest; tied values share their mean rank."""
    _, group, counts = np.unique(np.asarray(q), return_inverse=True, return_counts=True)
    first_rank = np.cumsum(counts) - counts
    return (first_rank + (counts - 1) / 2.0)[group.ravel()]


def rank_vote(q_list: Sequence[np.ndarray]) -> np.ndarray:
    """Borda count: the sum over sub-agents of each action's average rank."""
    return np.sum([average_ranks(q) for q in q_list], axis=0)


RULES: dict[str, VoteRule] = {"linear": linear_vote, "rank": rank_vote}


class VotingPolicy:
    """Execute the action with the highest vote among the sub-agents' Q vectors."""

    def __init__(
        self,
        sub_agents: Sequence[QFunction],
        sub_views: Sequence[Callable[[Any], np.ndarray]],
        rule: str | VoteRule = "linear",
    ) -> None:
        if len(sub_agents) != len(sub_views):
            raise ValueError(f"{len(sub_agents)} sub-agents but {len(sub_views)} views")
        self.sub_agents = list(sub_agents)
        self.sub_views = list(sub_views)
        self.rule = RULES[rule] if isinstance(rule, str) else rule

    def act(self, observation: Any) -> int:
        pairs = zip(self.sub_agents, self.sub_views, strict=True)
        q_list = [agent.q_values(view(observation)) for agent, view in pairs]
        return int(np.argmax(self.rule(q_list)))

    def reset(self) -> None:
        """Stateless: nothing to reset."""
