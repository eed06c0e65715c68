"""EnsembleAgent: the main agent picks a sub-agent, which acts greedily on its own view."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.dqn import DQNAgent, DQNConfig
from agents.ensemble import EnsembleAgent
from agents.policy import Policy


class StubQ:
    """Fixed Q vector; remembers the observations it was asked about."""

    def __init__(self, q: list[float]) -> None:
        self.q = np.asarray(q)
        self.seen: list[np.ndarray] = []

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        self.seen.append(np.asarray(obs))
        return self.q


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
    ensemble = EnsembleAgent(
        _main_agent(),
        [ca, ta],
        sub_views=[lambda o: o["ca"], lambda o: o["ta"]],
        main_view=lambda o: np.asarray(o["main"], dtype=np.float32),
    )
    return ensemble, ca, ta


def _obs(x: float) -> dict[str, np.ndarray]:
    return {"main": np.array([x]), "ca": np.array([1.0, 1.0]), "ta": np.array([2.0, 2.0, 2.0])}


def test_main_choice_selects_sub_agent_and_its_greedy_action():
    ensemble, ca, ta = _ensemble()
    assert ensemble.choose(_obs(+1.0)) == (2, 0)  # main picks CA; CA's greedy action
    np.testing.assert_array_equal(ca.seen[-1], [1.0, 1.0])  # CA saw its own view
    assert ta.seen == []  # the unchosen sub-agent is not consulted
    assert ensemble.choose(_obs(-1.0)) == (0, 1)  # main picks TA; TA's greedy action
    np.testing.assert_array_equal(ta.seen[-1], [2.0, 2.0, 2.0])
    assert ensemble.act(_obs(+1.0)) == 2 and ensemble.act(_obs(-1.0)) == 0


def test_explore_act_returns_env_action_and_learner_action():
    ensemble, _, _ = _ensemble()
    seen = set()
    for _ in range(100):  # epsilon = 1 at step 0: both sub-agents get chosen
        env_action, k = ensemble.explore_act(_obs(+1.0))
        assert env_action == (2, 0)[k]
        seen.add(k)
    assert seen == {0, 1}


def test_is_a_policy_and_checks_sizes():
    ensemble, ca, ta = _ensemble()
    assert isinstance(ensemble, Policy)
    with pytest.raises(ValueError, match="n_actions"):
        EnsembleAgent(_main_agent(), [ca, ta, ta], [lambda o: o] * 3, lambda o: o)
