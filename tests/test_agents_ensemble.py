"""EnsembleAgent: the main agent picks a sub-agent, which acts greedily on its own view."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.dqn import DQNAgent, DQNConfig
from agents.ensemble import EnsembleAgent
from agents.policy import Policy


class StubQ:
    """Fixed Q vector for every row; remembers the observations it was asked about."""

    def __init__(self, q: list[float]) -> None:
        self.q = np.asarray(q)
        self.seen: list[np.ndarray] = []

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        self.seen.append(obs)
        return self.q if obs.ndim == 1 else np.tile(self.q, (len(obs), 1))


class Key:
    """The view of one entry of a dict observation (or of a batch of them)."""

    def __init__(self, key: str) -> None:
        self.key = key

    def __call__(self, observation):
        return np.asarray(observation[self.key], dtype=np.float32)

    def batch(self, observations):
        return np.asarray(observations[self.key], dtype=np.float32)


def _main_agent() -> DQNAgent:
    """Main Q = [relu(x), relu(-x)] for the main view x: x > 0 picks 0 (CA), x < 0 picks 1."""
    agent = DQNAgent(1, 2, DQNConfig(hidden_sizes=(2,), seed=0))
    first, last = agent.online[0], agent.online[2]
    with torch.no_grad():
        first.weight.copy_(torch.tensor([[1.0], [-1.0]]))
        first.bias.zero_()
        last.weight.copy_(torch.eye(2))
        last.bias.zero_()
    return agent


def _ensemble() -> tuple[EnsembleAgent, StubQ, StubQ]:
    ca, ta = StubQ([0.0, 1.0, 5.0]), StubQ([9.0, 1.0, 2.0])  # greedy: CA -> 2, TA -> 0
    ensemble = EnsembleAgent(_main_agent(), [ca, ta], sub_views=[Key("ca"), Key("ta")],
                             main_view=Key("main"))
    return ensemble, ca, ta


def _obs(x: float) -> dict[str, np.ndarray]:
    return {"main": np.array([x]), "ca": np.array([1.0, 1.0]), "ta": np.array([2.0, 2.0, 2.0])}


def test_main_choice_selects_sub_agent_and_its_greedy_action():
    ensemble, ca, ta = _ensemble()
    assert ensemble.choose(_obs(+1.0)) == (2, 0)  # main picks CA; CA's greedy action
    np.testing.assert_array_equal(ca.seen[-1], [[1.0, 1.0]])  # each saw its own view
    np.testing.assert_array_equal(ta.seen[-1], [[2.0, 2.0, 2.0]])
    assert ensemble.choose(_obs(-1.0)) == (0, 1)  # main picks TA; TA's greedy action
    assert ensemble.act(_obs(+1.0)) == 2 and ensemble.act(_obs(-1.0)) == 0


def test_is_a_policy_and_checks_sizes():
    ensemble, ca, ta = _ensemble()
    assert isinstance(ensemble, Policy)
    with pytest.raises(ValueError, match="n_actions"):
        EnsembleAgent(_main_agent(), [ca, ta, ta], [Key("ca")] * 3, Key("main"))


def test_a_main_agent_that_sees_proposals_gets_them_one_hot_beside_its_view():
    ca, ta = StubQ([0.0, 1.0, 5.0]), StubQ([9.0, 1.0, 2.0])  # greedy: CA -> 2, TA -> 0
    main = DQNAgent(1 + 2 * 3, 2, DQNConfig(hidden_sizes=(4,), seed=0))
    ensemble = EnsembleAgent(main, [ca, ta], [Key("ca"), Key("ta")], Key("main"),
                             sees_proposals=True)
    assert ensemble.proposal_size(3) == 6
    np.testing.assert_array_equal(ensemble.main_input(_obs(0.5)),
                                  [0.5, 0, 0, 1, 1, 0, 0])
    batch = {key: np.stack([_obs(x)[key] for x in (0.5, -2.0)]) for key in ("main", "ca", "ta")}
    rows = ensemble.main_inputs(batch)
    np.testing.assert_array_equal(rows[1], ensemble.main_input(_obs(-2.0)))
    actions, chosen = ensemble.choose_batch(batch)
    pairs = list(zip(actions.tolist(), chosen.tolist(), strict=True))
    assert [ensemble.choose(_obs(x)) for x in (0.5, -2.0)] == pairs
