"""Acting on a batch: every row is what acting on that observation alone gives, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.dqn import DQNAgent, DQNConfig
from agents.ensemble import EnsembleAgent
from agents.networks import FORWARD_ROWS, build_q_network, q_values
from agents.policy import BatchPolicy, FlatView, GreedyQPolicy
from agents.voting import VotingPolicy, average_ranks, linear_vote, rank_vote

OBS_DIM, ACTIONS = 7, 5


def _observations(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, OBS_DIM)).astype(np.float32)


@pytest.mark.parametrize("dueling", [False, True])
def test_q_values_of_a_row_do_not_depend_on_the_batch_it_is_scored_in(dueling):
    network = build_q_network(OBS_DIM, ACTIONS, (16, 8), dueling)
    obs = _observations(2 * FORWARD_ROWS + 9)
    full = q_values(network, obs)
    assert full.shape == (len(obs), ACTIONS)
    for size in (1, 3, FORWARD_ROWS, FORWARD_ROWS + 1):
        part = q_values(network, obs[-size:])
        np.testing.assert_array_equal(part, full[-size:])
    for i in (0, 5, FORWARD_ROWS, len(obs) - 1):
        np.testing.assert_array_equal(q_values(network, obs[i]), full[i])


class _Slices:
    """A view that takes a few columns of flat rows (a sub-scene's entries)."""

    def __init__(self, columns: slice) -> None:
        self.columns = columns

    def __call__(self, observation):
        return np.asarray(observation, dtype=np.float32)[self.columns]

    def batch(self, observations):
        return np.asarray(observations, dtype=np.float32)[:, self.columns]


def _agent(obs_dim: int, n_actions: int, seed: int) -> DQNAgent:
    return DQNAgent(obs_dim, n_actions, DQNConfig(hidden_sizes=(12, 6), seed=seed))


def test_greedy_policy_batch_rows_are_its_single_actions():
    policy = GreedyQPolicy(_agent(OBS_DIM, ACTIONS, 1), FlatView())
    assert isinstance(policy, BatchPolicy)
    obs = _observations(70, seed=2)
    actions = policy.act_batch(obs)
    assert actions.tolist() == [policy.act(o) for o in obs]


def _subs():
    views = [_Slices(slice(0, 4)), _Slices(slice(3, 7))]
    return [_agent(4, ACTIONS, 3), _agent(4, ACTIONS, 4)], views


def _main_agent() -> DQNAgent:
    """Main Q = [relu(x), relu(-x)] of the first column x: its sign picks the sub-agent."""
    agent = DQNAgent(1, 2, DQNConfig(hidden_sizes=(2,), seed=0))
    first, last = agent.online[0], agent.online[2]
    with torch.no_grad():
        first.weight.copy_(torch.tensor([[1.0], [-1.0]]))
        first.bias.zero_()
        last.weight.copy_(torch.eye(2))
        last.bias.zero_()
    return agent


def test_ensemble_batch_rows_are_its_single_choices():
    subs, views = _subs()
    ensemble = EnsembleAgent(_main_agent(), subs, views, _Slices(slice(0, 1)))
    obs = _observations(40, seed=6)
    actions, chosen = ensemble.choose_batch(obs)
    singles = [ensemble.choose(o) for o in obs]
    assert actions.tolist() == [a for a, _ in singles]
    assert chosen.tolist() == [k for _, k in singles]
    assert len(set(chosen.tolist())) == 2  # both sub-agents act somewhere in the batch
    assert ensemble.act_batch(obs).tolist() == actions.tolist()


@pytest.mark.parametrize("rule", ["linear", "rank"])
def test_voting_batch_rows_are_its_single_votes(rule):
    subs, views = _subs()
    policy = VotingPolicy(subs, views, rule=rule)
    obs = _observations(50, seed=7)
    assert policy.act_batch(obs).tolist() == [policy.act(o) for o in obs]


def test_vote_rules_score_rows_as_vectors():
    rng = np.random.default_rng(8)
    q_list = [rng.integers(0, 3, size=(6, 4)).astype(float) for _ in range(2)]  # many ties
    q_list[0][2] = 1.0  # a constant row
    for rule in (linear_vote, rank_vote):
        rows = rule(q_list)
        for i in range(6):
            np.testing.assert_array_equal(rows[i], rule([q[i] for q in q_list]))
    np.testing.assert_array_equal(average_ranks(q_list[1])[3], average_ranks(q_list[1][3]))
