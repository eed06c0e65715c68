"""Double-DQN target, dueling head, DQN agent update, schedules, determinism, state round trip."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest
import torch

from agents.dqn import (
    DQNAgent,
    DQNConfig,
    double_dqn_targets,
)
from agents.networks import DuelingQNetwork, mlp_q_network

SMALL = DQNConfig(
    hidden_sizes=(16, 16), batch_size=8, learning_starts=8, buffer_capacity=64,
    epsilon_decay_steps=100, beta_anneal_steps=200, target_update_interval=5, seed=3,
)  # fmt: skip


@pytest.fixture(autouse=True)
def _single_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _feed(agent: DQNAgent, steps: int, seed: int = 0) -> list[float | None]:
    rng = np.random.default_rng(seed)
    losses = []
    for _ in range(steps):
        obs, next_obs = rng.normal(size=(2, agent.obs_dim)).astype(np.float32)
        action = agent.act(obs, explore=True)
        losses.append(
            agent.observe(obs, action, float(rng.normal()), next_obs, float(rng.random() < 0.9))
        )
    return losses


def test_double_dqn_targets_hand_computed():
    q_online_next = torch.tensor([[1.0, 3.0], [2.0, 0.0], [0.5, 0.5]])
    q_target_next = torch.tensor([[10.0, 20.0], [30.0, 40.0], [5.0, 7.0]])
    rewards = torch.tensor([1.0, -1.0, 0.5])
    discounts = torch.tensor([1.0, 1.0, 0.0])
    # online argmax: 1, 0, 0 (tie -> first); target values 20, 30, 5
    # y = 1 + .9*20 = 19;  -1 + .9*30 = 26;  0.5 + .9*0*5 = 0.5
    y = double_dqn_targets(q_online_next, q_target_next, rewards, discounts, gamma=0.9)
    torch.testing.assert_close(y, torch.tensor([19.0, 26.0, 0.5]))
    # plain DQN: max of the target net: 20, 40, 7 -> 19, 35, 0.5
    y_max = double_dqn_targets(q_target_next, q_target_next, rewards, discounts, gamma=0.9)
    torch.testing.assert_close(y_max, torch.tensor([19.0, 35.0, 0.5]))


def test_dueling_head_with_set_weights():
    net = DuelingQNetwork(obs_dim=2, n_actions=3, hidden=[2])
    with torch.no_grad():
        net.trunk[0].weight.copy_(torch.eye(2))
        net.trunk[0].bias.zero_()
        net.value.weight.copy_(torch.tensor([[1.0, 1.0]]))
        net.value.bias.fill_(0.5)
        net.advantage.weight.copy_(torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
        net.advantage.bias.copy_(torch.tensor([0.0, 0.0, -3.0]))
    # features relu([1, 2]) = [1, 2]; V = 3.5; A = [1, 2, 0], mean 1 -> Q = 3.5 + [0, 1, -1]
    q = net(torch.tensor([[1.0, 2.0]]))
    torch.testing.assert_close(q, torch.tensor([[3.5, 4.5, 2.5]]))


def test_dueling_advantages_are_mean_zero():
    torch.manual_seed(0)
    net = DuelingQNetwork(obs_dim=4, n_actions=5, hidden=[8, 8])
    obs = torch.randn(32, 4)
    with torch.no_grad():
        q = net(obs)
        value = net.value(net.trunk(obs))
    torch.testing.assert_close(q.mean(dim=1, keepdim=True), value)  # mean_a (A - mean A) = 0


def test_mlp_shapes():
    net = mlp_q_network(5, 3, [7, 4])
    assert [m.out_features for m in net if isinstance(m, torch.nn.Linear)] == [7, 4, 3]
    assert net(torch.zeros(2, 5)).shape == (2, 3)


def test_schedules_are_linear_in_env_steps():
    agent = DQNAgent(3, 2, SMALL)
    assert agent.epsilon == 1.0 and agent.beta == pytest.approx(0.4)
    _feed(agent, 50)
    assert agent.epsilon == pytest.approx(1.0 + 0.5 * (0.05 - 1.0))
    assert agent.beta == pytest.approx(0.4 + 0.25 * 0.6)
    _feed(agent, 200)
    assert agent.epsilon == pytest.approx(0.05) and agent.beta == 1.0


@pytest.mark.parametrize("double, loss", [(True, "huber"), (False, "huber"), (True, "squared")])
def test_update_loss_and_priorities_use_raw_td_error(double, loss):
    config = dataclasses.replace(SMALL, double=double, learning_starts=10_000, huber_delta=0.5,
                                 loss=loss)
    agent = DQNAgent(3, 4, config)
    _feed(agent, 40)  # no updates yet (learning_starts)
    sampled, written = [], []
    sample, update_priorities = agent.buffer.sample, agent.buffer.update_priorities

    def recording_sample(batch_size, beta):
        sampled.append(sample(batch_size, beta))
        return sampled[-1]

    def recording_update(indices, td_errors):
        written.append((indices, td_errors))
        update_priorities(indices, td_errors)

    agent.buffer.sample = recording_sample
    agent.buffer.update_priorities = recording_update
    with torch.no_grad():  # what the update must compute, from the pre-update networks
        online_before = [p.clone() for p in agent.online.parameters()]
    agent_loss = agent.update()
    batch = sampled[0]
    reference = DQNAgent(3, 4, config)
    with torch.no_grad():
        for p, saved in zip(reference.online.parameters(), online_before, strict=True):
            p.copy_(saved)
        next_obs = torch.from_numpy(batch.next_obs)
        q_next_target = agent.target(next_obs)
        q_next_online = reference.online(next_obs) if double else q_next_target
        best = q_next_online.argmax(1)
        y = torch.from_numpy(batch.rewards) + 0.99 * torch.from_numpy(batch.discounts) * (
            q_next_target.gather(1, best[:, None]).squeeze(1)
        )
        q = (
            reference.online(torch.from_numpy(batch.obs))
            .gather(1, torch.from_numpy(batch.actions)[:, None])
            .squeeze(1)
        )
        td = (y - q).numpy()
        elementwise = (np.where(np.abs(td) < 0.5, 0.5 * td**2, 0.5 * (np.abs(td) - 0.25))
                       if loss == "huber" else td**2)
    np.testing.assert_array_equal(written[0][0], batch.indices)
    np.testing.assert_allclose(written[0][1], td, rtol=1e-5, atol=1e-6)
    assert agent_loss == pytest.approx(float(np.mean(batch.weights * elementwise)), rel=1e-5)
    assert not all(
        torch.equal(a, b) for a, b in zip(agent.online.parameters(), online_before, strict=True)
    )


def test_target_network_hard_copy_every_interval():
    agent = DQNAgent(3, 2, SMALL)
    _feed(agent, 8 + 4)  # updates at steps 8..12 -> 5 updates -> one hard copy at update 5
    assert agent.counters.updates == 5
    for t, o in zip(agent.target.parameters(), agent.online.parameters(), strict=True):
        assert torch.equal(t, o)
    _feed(agent, 1)
    assert not all(
        torch.equal(t, o)
        for t, o in zip(agent.target.parameters(), agent.online.parameters(), strict=True)
    )


def test_act_greedy_and_exploring():
    agent = DQNAgent(3, 4, SMALL)
    obs = np.array([0.1, -0.2, 0.3], dtype=np.float32)
    assert agent.act(obs) == int(np.argmax(agent.q_values(obs)))
    assert agent.q_values(np.stack([obs, obs])).shape == (2, 4)
    actions = {agent.act(obs, explore=True) for _ in range(200)}  # epsilon = 1 at step 0
    assert actions == {0, 1, 2, 3}


def test_same_seed_same_run_and_different_seed_differs():
    a, b = DQNAgent(3, 2, SMALL), DQNAgent(3, 2, SMALL)
    c = DQNAgent(3, 2, dataclasses.replace(SMALL, seed=4))
    losses_a, losses_b, losses_c = _feed(a, 60), _feed(b, 60), _feed(c, 60)
    assert losses_a == losses_b and losses_a != losses_c
    for p, q in zip(a.online.parameters(), b.online.parameters(), strict=True):
        assert torch.equal(p, q)


def test_state_dict_round_trip_continues_identically():
    config = dataclasses.replace(SMALL, dueling=True)
    original = DQNAgent(3, 2, config)
    _feed(original, 40)
    file = io.BytesIO()
    torch.save(original.state_dict(), file)
    file.seek(0)
    restored = DQNAgent(3, 2, config)
    _feed(restored, 5, seed=2)  # diverge first: everything must be overwritten by the load
    restored.load_state_dict(torch.load(file, weights_only=True))
    assert _feed(original, 30, seed=1) == _feed(restored, 30, seed=1)
    for p, q in zip(original.target.parameters(), restored.target.parameters(), strict=True):
        assert torch.equal(p, q)


def test_an_unknown_loss_is_refused_naming_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown loss 'l1'; valid losses: \['huber', 'sq"):
        dataclasses.replace(SMALL, loss="l1")


def test_state_dict_without_buffer_and_mismatch():
    agent = DQNAgent(3, 2, SMALL)
    _feed(agent, 20)
    state = agent.state_dict(include_buffer=False)
    assert "buffer" not in state
    fresh = DQNAgent(3, 2, SMALL)
    fresh.load_state_dict(state)
    assert len(fresh.buffer) == 0 and fresh.counters.env_steps == 20
    with pytest.raises(ValueError, match="obs_dim"):
        DQNAgent(4, 2, SMALL).load_state_dict(state)
    with pytest.raises(ValueError, match=r"config mismatch \(gamma: saved 0.99, here 0.9\)"):
        DQNAgent(3, 2, dataclasses.replace(SMALL, gamma=0.9)).load_state_dict(state)
    del state["config"]["loss"]  # written before the loss was a field: it trained with Huber
    DQNAgent(3, 2, SMALL).load_state_dict(state)
    with pytest.raises(ValueError, match="loss: saved 'huber', here 'squared'"):
        DQNAgent(3, 2, dataclasses.replace(SMALL, loss="squared")).load_state_dict(state)
    state["config"]["hidden_sizes"] = (8, 8)  # a config that lies about the weights' shapes
    with pytest.raises(RuntimeError, match="size mismatch"):
        DQNAgent(3, 2, dataclasses.replace(SMALL, hidden_sizes=(8, 8))).load_state_dict(state)
