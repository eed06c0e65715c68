"""Voting baselines: combine sub-agents' Q vectors into one score per action.

Each rule returns the summed scores; ``VotingPolicy`` executes their argmax, and ``np.argmax``
breaks ties towards the lowest action index. Scores compare floats exactly: Q values that
differ in the last bit are not ties. The rules take Q vectors (A,) or batches of them (E, A),
row by row: a batch's scores are bit for bit the rows' own.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from agents.policy import QFunction, View

VoteRule = Callable[[Sequence[np.ndarray]], np.ndarray]


def linear_vote(q_list: Sequence[np.ndarray]) -> np.ndarray:
    """Sum of each Q vector min-max normalised to [0, 1].

    A constant Q vector (no preference) normalises to all zeros, so it adds nothing instead of
    dividing by zero.
    """
    total = np.zeros_like(np.asarray(q_list[0], dtype=np.float64))
    for q in q_list:
        q = np.asarray(q, dtype=np.float64)
        low = q.min(axis=-1, keepdims=True)
        spread = q.max(axis=-1, keepdims=True) - low
        scaled = (q - low) / np.where(spread > 0, spread, 1.0)
        total += np.where(spread > 0, scaled, 0.0)
    return total


def average_ranks(q: np.ndarray) -> np.ndarray:
    """Rank 0 for the smallest value ... n-1 for the largest; tied values share their mean rank
    (along the last axis)."""
    q = np.asarray(q)
    below = (q[..., None, :] < q[..., :, None]).sum(axis=-1)
    equal = (q[..., None, :] == q[..., :, None]).sum(axis=-1)
    return below + (equal - 1) / 2.0


def rank_vote(q_list: Sequence[np.ndarray]) -> np.ndarray:
    """Borda count: the sum over sub-agents of each action's average rank."""
    return np.sum([average_ranks(q) for q in q_list], axis=0)


RULES: dict[str, VoteRule] = {"linear": linear_vote, "rank": rank_vote}


class VotingPolicy:
    """Execute the action with the highest vote among the sub-agents' Q vectors."""

    def __init__(
        self,
        sub_agents: Sequence[QFunction],
        sub_views: Sequence[View],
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

    def act_batch(self, observations: Any) -> np.ndarray:
        """`act` of a batch of observations: actions (E,)."""
        pairs = zip(self.sub_agents, self.sub_views, strict=True)
        q_list = [agent.q_values(view.batch(observations)) for agent, view in pairs]
        return np.argmax(self.rule(q_list), axis=-1)

    def reset(self) -> None:
        """Stateless: nothing to reset."""
