"""agents.cleanrl_dqn: CleanRL's DQN on any vector env with next-step autoreset, seeded."""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces

from agents import cleanrl_dqn
from agents.cleanrl_dqn import Hyperparameters


class Corridor:
    """N environments on a line: action 1 steps right, 0 left; the end (x = 3) is the goal
    (+1, terminated); after 8 steps truncated. Next-step autoreset, as Gymnasium's native
    vector envs do."""

    def __init__(self, num_envs: int = 4) -> None:
        self.num_envs = num_envs
        self.single_observation_space = spaces.Box(-10, 10, (2,), np.float32)
        self.single_action_space = spaces.Discrete(2)
        self.action_space = spaces.MultiDiscrete([2] * num_envs)
        self.crossings = 0
        """Steps that only restarted an ended environment."""

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)
        self.x = self.rng.integers(0, 2, self.num_envs)
        self.t = np.zeros(self.num_envs, dtype=np.int64)
        self.ended = np.zeros(self.num_envs, dtype=bool)
        return self._obs(), {}

    def _obs(self):
        return np.stack([self.x, self.t], axis=1).astype(np.float32)

    def step(self, actions):
        restart = self.ended.copy()
        self.crossings += int(restart.sum())
        self.x = np.where(restart, self.rng.integers(0, 2, self.num_envs),
                          self.x + np.where(np.asarray(actions) == 1, 1, -1))
        self.t = np.where(restart, 0, self.t + 1)
        terminated = ~restart & (self.x >= 3)
        truncated = ~restart & ~terminated & (self.t >= 8)
        self.ended = terminated | truncated
        return (self._obs(), terminated.astype(np.float32), terminated, truncated, {})


HYPER = Hyperparameters(buffer_size=500, learning_starts=32, batch_size=16,
                        target_network_frequency=64, learning_rate=1e-3, gamma=0.5)


def _parameters(network: torch.nn.Module) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in network.parameters()]


def test_a_run_is_a_function_of_its_seed():
    first = _parameters(cleanrl_dqn.train(Corridor(), HYPER, 400, seed=3))
    again = _parameters(cleanrl_dqn.train(Corridor(), HYPER, 400, seed=3))
    other = _parameters(cleanrl_dqn.train(Corridor(), HYPER, 400, seed=4))
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(first, other, strict=True))


def test_the_restarting_steps_are_not_stored_and_progress_sees_every_batch_step():
    envs, seen = Corridor(), []
    learner_steps = 400
    cleanrl_dqn.train(envs, HYPER, learner_steps, seed=0,
                      progress=lambda steps, q, epsilon: seen.append((steps, epsilon)))
    assert [s for s, _ in seen] == list(range(4, learner_steps + 1, 4))
    assert seen[0][1] == 1.0 and seen[-1][1] == HYPER.end_e
    assert envs.crossings > 0


def test_the_corridor_is_learned_greedily_with_its_values():
    q_network = cleanrl_dqn.train(Corridor(), HYPER, 3000, seed=0)
    start = np.array([[0, 0], [1, 1], [2, 2]], dtype=np.float32)
    assert q_network.greedy(start).tolist() == [1, 1, 1]
    with torch.no_grad():
        right = q_network(torch.as_tensor(start))[:, 1].numpy()
    np.testing.assert_allclose(right, [0.25, 0.5, 1.0], atol=0.1)  # gamma^(steps to go - 1)


def test_epsilon_falls_linearly_then_stays():
    assert cleanrl_dqn.linear_schedule(1.0, 0.1, 10, 0) == 1.0
    assert np.isclose(cleanrl_dqn.linear_schedule(1.0, 0.1, 10, 5), 0.55)
    assert cleanrl_dqn.linear_schedule(1.0, 0.1, 10, 50) == 0.1
