"""Voting rules against hand-computed examples, including ties."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policy import Policy
from agents.voting import VotingPolicy, average_ranks, linear_vote, rank_vote


def test_linear_vote_hand_computed():
    # [1, 3, 2] -> (q - 1) / 2 = [0, 1, .5];  [4, 0, 4] -> q / 4 = [1, 0, 1];  sum [1, 1, 1.5]
    np.testing.assert_allclose(linear_vote([np.array([1, 3, 2]), np.array([4, 0, 4])]), [1, 1, 1.5])


def test_linear_vote_constant_vector_adds_nothing():
    np.testing.assert_allclose(linear_vote([np.full(3, 5.0), np.array([0, 1, 2])]), [0, 0.5, 1])


def test_average_ranks_with_ties():
    # sorted: 1, 1 (ranks 0, 1 -> 0.5), 2 (rank 2), 3, 3 (ranks 3, 4 -> 3.5)
    np.testing.assert_allclose(average_ranks(np.array([3, 1, 3, 2, 1])), [3.5, 0.5, 3.5, 2, 0.5])
    np.testing.assert_allclose(average_ranks(np.array([2.0, 2.0, 2.0])), [1, 1, 1])


def test_rank_vote_hand_computed():
    # [1, 3, 2] -> [0, 2, 1];  [4, 0, 4] -> [1.5, 0, 1.5];  sum [1.5, 2, 2.5]
    np.testing.assert_allclose(rank_vote([np.array([1, 3, 2]), np.array([4, 0, 4])]), [1.5, 2, 2.5])


class StubQ:
    def __init__(self, q: list[float]) -> None:
        self.q = np.asarray(q, dtype=np.float64)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return self.q * obs[0]  # depends on the view, to check views are applied


def test_voting_policy_uses_views_and_breaks_ties_low():
    subs = [StubQ([1, 3, 2]), StubQ([4, 0, 4])]
    views = [lambda o: o["a"], lambda o: o["b"]]
    obs = {"a": np.array([1.0]), "b": np.array([1.0])}
    assert VotingPolicy(subs, views, "linear").act(obs) == 2
    assert VotingPolicy(subs, views, rank_vote).act(obs) == 2
    # Opposed preferences: [0, 1] + [1, 0] normalise/rank to equal totals -> lowest index.
    tie = [StubQ([0, 1]), StubQ([1, 0])]
    for rule in ("linear", "rank"):
        policy = VotingPolicy(tie, views, rule)
        assert policy.act(obs) == 0
        assert isinstance(policy, Policy)
    # The view matters: scaling sub-agent a's Q by -1 flips its preference.
    flipped = {"a": np.array([-1.0]), "b": np.array([1.0])}
    assert VotingPolicy(tie, views, "linear").act(flipped) == 0  # [1, 0] + [1, 0]
    # -[1, 3, 2] ranks [2, 0, 1];  [4, 0, 4] ranks [1.5, 0, 1.5];  sum [3.5, 0, 2.5]
    assert VotingPolicy(subs, views, "rank").act(flipped) == 0


def test_rank_ties_go_to_the_normalised_q_sum_not_to_action_0():
    """[0, 9, 10] and [10, 9, 0] rank [0, 1, 2] and [2, 1, 0]: a three-way tie at 2. Their
    normalised sums are [1, 1.8, 1]: the middle action, which both sub-agents nearly like best."""
    subs = [StubQ([0, 9, 10]), StubQ([10, 9, 0])]
    views = [lambda o: o["a"], lambda o: o["b"]]
    obs = {"a": np.array([1.0]), "b": np.array([1.0])}
    assert np.all(rank_vote([s.q for s in subs]) == 2.0)
    assert VotingPolicy(subs, views, "rank").act(obs) == 1
    assert VotingPolicy(subs, views, rank_vote).act(obs) == 0  # a bare rule: lowest index


def test_an_unknown_rule_names_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown voting rule 'borda'; valid rules: "
                                         r"\['linear', 'rank'\]"):
        VotingPolicy([], [], "borda")
