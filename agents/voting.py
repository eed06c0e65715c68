"""Voting baselines: combine sub-agents' Q vectors into one score per action.

Each rule returns the summed scores; ``VotingPolicy`` executes their argmax. Rank sums tie
often (in a sample of 430 steps of the shipped sub-agents, 107 had a tie at the top), and an
argmax alone would hand every tie to action 0 (east), so a rule may name a tie-break
(`TIE_BREAKS`): the Borda count's ties go to the tied action with the highest min-max
normalised Q sum, and only ties there too go to the lowest index. Scores compare floats
exactly: Q values that differ in the last bit are not ties. The rules take Q vectors (A,) or
batches of them (E, A), row by row: a batch's scores are bit for bit the rows' own.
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
TIE_BREAKS: dict[str, VoteRule] = {"rank": linear_vote}
"""A named rule's tie-break: the rule that decides among the actions tied at the top."""


def best_actions(scores: np.ndarray, tie_scores: np.ndarray | None = None) -> np.ndarray:
    """The argmax of ``scores`` along the last axis; among tied maxima, the one with the
    highest ``tie_scores`` (then the lowest index)."""
    if tie_scores is None:
        return np.argmax(scores, axis=-1)
    tied = scores == scores.max(axis=-1, keepdims=True)
    return np.argmax(np.where(tied, tie_scores, -np.inf), axis=-1)


class VotingPolicy:
    """Execute the action with the highest vote among the sub-agents' Q vectors."""

    def __init__(
        self,
        sub_agents: Sequence[QFunction],
        sub_views: Sequence[View],
        rule: str | VoteRule = "linear",
        tie_break: VoteRule | None = None,
    ) -> None:
        """``rule`` by name (`RULES`, with its `TIE_BREAKS` entry unless ``tie_break`` is
        given) or a function; ``tie_break`` None with a function: ties go to the lowest index."""
        if len(sub_agents) != len(sub_views):
            raise ValueError(f"{len(sub_agents)} sub-agents but {len(sub_views)} views")
        if isinstance(rule, str) and rule not in RULES:
            raise ValueError(f"unknown voting rule {rule!r}; valid rules: {list(RULES)}")
        self.sub_agents = list(sub_agents)
        self.sub_views = list(sub_views)
        self.rule = RULES[rule] if isinstance(rule, str) else rule
        self.tie_break = tie_break or (TIE_BREAKS.get(rule) if isinstance(rule, str) else None)

    def act(self, observation: Any) -> int:
        pairs = zip(self.sub_agents, self.sub_views, strict=True)
        return int(self._choose([agent.q_values(view(observation)) for agent, view in pairs]))

    def act_batch(self, observations: Any) -> np.ndarray:
        """`act` of a batch of observations: actions (E,)."""
        pairs = zip(self.sub_agents, self.sub_views, strict=True)
        return self._choose([agent.q_values(view.batch(observations)) for agent, view in pairs])

    def _choose(self, q_list: list[np.ndarray]) -> np.ndarray:
        tie_scores = None if self.tie_break is None else self.tie_break(q_list)
        return best_actions(self.rule(q_list), tie_scores)

    def reset(self) -> None:
        """Stateless: nothing to reset."""
