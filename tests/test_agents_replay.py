"""Sum tree and replay buffers: exactness, sampling distribution, IS weights, round trips."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from scipy import stats

from agents.replay import PrioritizedReplayBuffer, SumTree, UniformReplayBuffer


def _filled_per(n: int, capacity: int, alpha: float, seed: int = 0, obs_dim: int = 3):
    rng = np.random.default_rng(seed)
    buffer = PrioritizedReplayBuffer(capacity, obs_dim, alpha=alpha, rng=rng)
    obs = np.arange(n * obs_dim, dtype=np.float32).reshape(n, obs_dim)
    buffer.add_batch(obs, np.arange(n) % 4, np.arange(n), obs + 1, np.ones(n))
    return buffer


# -- SumTree -------------------------------------------------------------------------------


def test_tree_total_exact_after_1e6_vectorised_updates():
    rng = np.random.default_rng(1)
    capacity = 3000  # not a power of two: exercises the padding
    tree = SumTree(capacity)
    leaves = np.zeros(capacity)
    for _ in range(1000):  # 1000 batches x 1000 updates = 1e6, with duplicates in each batch
        indices = rng.integers(0, capacity, size=1000)
        priorities = rng.exponential(size=1000) * 10.0 ** rng.integers(-3, 4, size=1000)
        tree.update(indices, priorities)
        _, last = np.unique(indices[::-1], return_index=True)
        keep = len(indices) - 1 - last
        leaves[indices[keep]] = priorities[keep]
    np.testing.assert_array_equal(tree.get(np.arange(capacity)), leaves)
    assert tree.total() == pytest.approx(np.sum(leaves), rel=1e-12, abs=0)
    assert tree.min() == leaves.min()


def test_tree_duplicate_indices_last_write_wins():
    tree = SumTree(5)
    tree.update(np.array([0, 1, 2, 3, 4]), np.ones(5))
    tree.update(np.array([2, 2, 4, 2, 4]), np.array([7.0, 8.0, 0.5, 9.0, 0.25]))
    np.testing.assert_array_equal(tree.get(np.arange(5)), [1.0, 1.0, 9.0, 1.0, 0.25])
    assert tree.total() == 12.25
    assert tree.min() == 0.25
    tree.update(np.array([3]), np.array([2.0]))  # single-index path
    assert tree.total() == 13.25


def test_tree_single_and_batch_paths_agree_bitwise():
    rng = np.random.default_rng(2)
    one, batch = SumTree(1000), SumTree(1000)
    for _ in range(300):
        index, priority = int(rng.integers(1000)), float(rng.random())
        one.update(np.array([index]), priority)
        batch.update(np.array([index, index]), np.array([123.0, priority]))
    np.testing.assert_array_equal(one._sum, batch._sum)
    np.testing.assert_array_equal(one._min, batch._min)


def test_find_prefixsum_matches_cumsum_searchsorted():
    rng = np.random.default_rng(3)
    for capacity in (1, 2, 7, 64, 1000):
        tree = SumTree(capacity)
        # Multiples of 1/8 (some zero) keep every partial sum exact, so the comparison is exact.
        priorities = rng.integers(0, 40, size=capacity) / 8.0
        priorities[0] = max(priorities[0], 0.125)
        tree.update(np.arange(capacity), priorities)
        cumsum = np.cumsum(priorities)
        values = np.concatenate([rng.random(500) * cumsum[-1], cumsum[:-1], [0.0]])
        values = values[values < cumsum[-1]]
        expected = np.searchsorted(cumsum, values, side="right")
        np.testing.assert_array_equal(tree.find_prefixsum(values), expected)


def test_tree_rejects_bad_input():
    tree = SumTree(4)
    with pytest.raises(IndexError):
        tree.update(np.array([4]), np.array([1.0]))
    with pytest.raises(ValueError):
        tree.update(np.array([0, 1]), np.array([1.0, np.nan]))
    with pytest.raises(ValueError):
        tree.update(np.array([0]), np.array([-1.0]))


# -- PrioritizedReplayBuffer ---------------------------------------------------------------


def test_sampling_frequencies_follow_priorities():
    alpha, n = 0.6, 20
    buffer = _filled_per(n, capacity=32, alpha=alpha)
    td = np.linspace(0.05, 3.0, n)
    buffer.update_priorities(np.arange(n), td)
    counts = np.zeros(n)
    for _ in range(400):  # 400 x 250 = 1e5 draws
        counts += np.bincount(buffer.sample(250, beta=0.4).indices, minlength=n)
    expected_p = (td + buffer.eps) ** alpha
    expected = counts.sum() * expected_p / expected_p.sum()
    _, p_value = stats.chisquare(counts, expected)
    assert p_value > 0.001


def test_importance_weights_match_brute_force():
    alpha, beta, n = 0.7, 0.5, 50
    buffer = _filled_per(n, capacity=64, alpha=alpha)
    td = np.random.default_rng(4).exponential(size=n)
    buffer.update_priorities(np.arange(n), td)
    batch = buffer.sample(32, beta)
    p = (np.abs(td) + buffer.eps) ** alpha
    probabilities = p / p.sum()
    all_weights = (n * probabilities) ** -beta
    expected = all_weights[batch.indices] / all_weights.max()
    np.testing.assert_allclose(batch.weights, expected, rtol=1e-6)
    np.testing.assert_array_equal(batch.actions, batch.indices % 4)  # rows belong to indices
    np.testing.assert_array_equal(batch.next_obs, batch.obs + 1)


def test_alpha_zero_is_uniform():
    n = 10
    buffer = _filled_per(n, capacity=16, alpha=0.0)
    buffer.update_priorities(np.arange(n), np.arange(n) * 100.0)
    batch = buffer.sample(1000, beta=0.4)
    np.testing.assert_array_equal(batch.weights, np.ones(1000))
    counts = np.bincount(batch.indices, minlength=n)
    np.testing.assert_array_equal(counts, np.full(n, 100))  # stratified: exactly 1/n each


def test_new_transitions_get_max_priority_and_duplicates_ok():
    buffer = _filled_per(4, capacity=8, alpha=1.0)
    buffer.update_priorities(np.array([1, 1, 2]), np.array([5.0, 2.0, 3.0]))  # last 1 wins
    np.testing.assert_allclose(buffer._tree.get([1, 2]), [2.0 + 1e-6, 3.0 + 1e-6])
    buffer.add(np.zeros(3), 0, 0.0, np.zeros(3), 0.0)
    assert buffer._tree.get([4])[0] == pytest.approx(5.0 + 1e-6)  # max seen, though overwritten


def test_ring_wraps_and_only_samples_stored():
    buffer = _filled_per(3, capacity=5, alpha=0.6)
    assert len(buffer) == 3
    assert set(buffer.sample(64, 1.0).indices) <= {0, 1, 2}
    buffer.add_batch(np.full((4, 3), -1.0), np.zeros(4), np.zeros(4), np.zeros((4, 3)), np.zeros(4))
    assert len(buffer) == 5
    np.testing.assert_array_equal(buffer._obs[:, 0], [-1, -1, 6, -1, -1])  # slots 3,4,0,1


def test_state_dict_round_trip_through_weights_only_load():
    buffer = _filled_per(30, capacity=40, alpha=0.6, seed=5)
    buffer.update_priorities(np.arange(10), np.arange(10.0))
    file = io.BytesIO()
    torch.save(buffer.state_dict(), file)
    file.seek(0)
    state = torch.load(file, weights_only=True)
    restored = PrioritizedReplayBuffer(40, 3, alpha=0.6, rng=np.random.default_rng(99))
    restored.load_state_dict(state)
    a, b = buffer.sample(16, 0.5), restored.sample(16, 0.5)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(a.obs, b.obs)
    with pytest.raises(ValueError, match="obs_dim"):
        PrioritizedReplayBuffer(40, 4, rng=np.random.default_rng(0)).load_state_dict(state)


def test_uniform_buffer_interface():
    rng = np.random.default_rng(6)
    buffer = UniformReplayBuffer(10, 2, rng=rng)
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(4)
    for i in range(12):
        buffer.add(np.full(2, i), i % 3, float(i), np.full(2, i + 1), 1.0)
    batch = buffer.sample(500, beta=0.4)
    assert len(buffer) == 10
    np.testing.assert_array_equal(batch.weights, np.ones(500))
    assert set(batch.indices) == set(range(10))
    buffer.update_priorities(batch.indices, np.ones(500))  # accepted, no effect
    restored = UniformReplayBuffer(10, 2, rng=np.random.default_rng(0))
    restored.load_state_dict(buffer.state_dict())
    np.testing.assert_array_equal(buffer.sample(8).indices, restored.sample(8).indices)
