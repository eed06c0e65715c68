"""Experience replay: a vectorised sum tree and prioritised / uniform ring buffers.

The prioritised buffer is the proportional variant of Schaul et al. (2015), "Prioritized
Experience Replay": transition ``i`` is sampled with probability ``P(i) = p_i / sum_k p_k`` where
``p_i = (|delta_i| + eps) ** alpha``, and its loss is scaled by the importance-sampling weight
``w_i = (N P(i)) ** -beta / max_j w_j``.

Both buffers share one interface (``add``, ``add_batch``, ``sample``, ``update_priorities``,
``state_dict``, ``load_state_dict``, ``len``) so a learner can switch between them with a flag.
State dicts hold torch tensors and plain Python values only, so they load with
``torch.load(..., weights_only=True)``. Like ``nn.Module.state_dict`` the tensors share memory
with the live buffer: save (or clone) them before adding more transitions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch


class SumTree:
    """Binary sum tree (plus a min tree) over ``capacity`` non-negative float64 priorities.

    The leaves are padded to a power of two and stored heap-style: node ``n`` has children
    ``2n`` and ``2n + 1``, the root is node 1 and leaf ``i`` is node ``leaves + i``. Parents are
    always recomputed from their children (never updated by deltas), so the root equals the
    tree-ordered sum of the leaves no matter how many updates were made: no drift accumulates.
    Unused leaves hold 0 in the sum tree and +inf in the min tree, so ``min()`` is the minimum
    over the leaves that were written.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._leaves = 1 << (capacity - 1).bit_length()
        self._depth = self._leaves.bit_length() - 1
        self._shifts = np.arange(self._depth + 1)
        self._sum = np.zeros(2 * self._leaves, dtype=np.float64)
        self._min = np.full(2 * self._leaves, np.inf, dtype=np.float64)

    def update(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set leaf ``indices[j]`` to ``priorities[j]``; a repeated index keeps its last value."""
        indices = np.asarray(indices, dtype=np.int64).ravel()
        priorities = np.asarray(priorities, dtype=np.float64)
        if indices.size == 1:  # the per-env-step path, in O(1) numpy calls instead of O(depth)
            index, priority = int(indices[0]), float(priorities.item())
            self._check(index, index, priority, priority)
            self._update_one(index, priority)
            return
        if indices.size == 0:
            return
        priorities = np.broadcast_to(priorities, indices.shape)
        self._check(indices.min(), indices.max(), priorities.min(), priorities.max())
        # np.unique on the reversed array returns each index's first position there, i.e. its
        # last position in the original: this makes "last write wins" explicit.
        _, reversed_first = np.unique(indices[::-1], return_index=True)
        keep = indices.size - 1 - reversed_first
        nodes = indices[keep] + self._leaves
        self._sum[nodes] = priorities[keep]
        self._min[nodes] = priorities[keep]
        for _ in range(self._depth):
            nodes = nodes >> 1  # duplicate parents are harmless: they all get the same value
            left, right = 2 * nodes, 2 * nodes + 1
            self._sum[nodes] = self._sum[left] + self._sum[right]
            self._min[nodes] = np.minimum(self._min[left], self._min[right])

    def _check(self, low_index: int, high_index: int, low: float, high: float) -> None:
        if low_index < 0 or high_index >= self.capacity:
            raise IndexError(f"leaf indices must lie in [0, {self.capacity})")
        if not 0.0 <= low <= high < np.inf:  # also rejects NaN
            raise ValueError("priorities must be finite and non-negative")

    def _update_one(self, index: int, priority: float) -> None:
        # Along a leaf-to-root path every node is (its child on the path) + (that child's
        # sibling), and the siblings are unchanged, so the new path sums are a cumulative sum:
        # the same additions, in the same order, as the level loop, in a few numpy calls.
        path = (index + self._leaves) >> self._shifts
        siblings = path[:-1] ^ 1
        self._sum[path] = np.cumsum(np.concatenate(([priority], self._sum[siblings])))
        self._min[path] = np.minimum.accumulate(np.concatenate(([priority], self._min[siblings])))

    def get(self, indices: np.ndarray) -> np.ndarray:
        """Priorities stored at leaf ``indices``."""
        return self._sum[np.asarray(indices, dtype=np.int64) + self._leaves]

    def total(self) -> float:
        """Sum of all priorities."""
        return float(self._sum[1])

    def min(self) -> float:
        """Smallest priority written so far (+inf for an empty tree)."""
        return float(self._min[1])

    def find_prefixsum(self, values: np.ndarray) -> np.ndarray:
        """For each value in ``[0, total)``, the first leaf whose cumulative sum exceeds it.

        Equivalent to ``np.searchsorted(np.cumsum(leaves), values, side="right")``, in
        ``O(len(values) * log capacity)``: all values descend the tree together, one level per
        vectorised step. Results are clamped to ``[0, capacity)`` so rounding at the top end can
        never return a padding leaf.
        """
        values = np.array(values, dtype=np.float64).ravel()
        nodes = np.ones(values.shape, dtype=np.int64)
        for _ in range(self._depth):
            left = 2 * nodes
            left_sum = self._sum[left]
            go_right = values >= left_sum
            values = np.where(go_right, values - left_sum, values)
            nodes = left + go_right
        return np.minimum(nodes - self._leaves, self.capacity - 1)


@dataclass(frozen=True)
class Batch:
    """A sampled minibatch; row ``j`` of every array belongs to transition ``indices[j]``."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    discounts: np.ndarray
    indices: np.ndarray
    weights: np.ndarray


class _RingStorage:
    """Fixed-capacity ring of transitions; the oldest transition is overwritten first."""

    def __init__(self, capacity: int, obs_dim: int, rng: np.random.Generator) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.obs_dim = obs_dim
        self._rng = rng
        self._obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self._actions = np.zeros(capacity, dtype=np.int64)
        self._rewards = np.zeros(capacity, dtype=np.float32)
        self._next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self._discounts = np.zeros(capacity, dtype=np.float32)
        self._position = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, discount: float
    ) -> None:
        """Store one transition; ``discount`` is 0 at a terminal step and 1 otherwise."""
        self.add_batch(
            np.asarray(obs)[None], np.asarray([action]), np.asarray([reward]),
            np.asarray(next_obs)[None], np.asarray([discount]),
        )  # fmt: skip

    def add_batch(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        discounts: np.ndarray,
    ) -> np.ndarray:
        """Store ``len(actions)`` (at most ``capacity``) transitions; returns their slots."""
        n = len(actions)
        if n > self.capacity:
            raise ValueError(f"cannot add {n} transitions to a buffer of capacity {self.capacity}")
        slots = (self._position + np.arange(n)) % self.capacity
        self._obs[slots] = obs
        self._actions[slots] = actions
        self._rewards[slots] = rewards
        self._next_obs[slots] = next_obs
        self._discounts[slots] = discounts
        self._position = (self._position + n) % self.capacity
        self._size = min(self._size + n, self.capacity)
        return slots

    def _gather(self, indices: np.ndarray, weights: np.ndarray) -> Batch:
        return Batch(
            obs=self._obs[indices],
            actions=self._actions[indices],
            rewards=self._rewards[indices],
            next_obs=self._next_obs[indices],
            discounts=self._discounts[indices],
            indices=indices,
            weights=weights,
        )

    def _check_nonempty(self) -> None:
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")

    def state_dict(self) -> dict[str, Any]:
        """Stored transitions, ring position and sampling RNG state."""
        n = self._size
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "position": self._position,
            "size": n,
            "obs": torch.from_numpy(self._obs[:n]),
            "actions": torch.from_numpy(self._actions[:n]),
            "rewards": torch.from_numpy(self._rewards[:n]),
            "next_obs": torch.from_numpy(self._next_obs[:n]),
            "discounts": torch.from_numpy(self._discounts[:n]),
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a ``state_dict`` taken from a buffer with the same capacity and obs_dim."""
        for key, mine in (("capacity", self.capacity), ("obs_dim", self.obs_dim)):
            if state[key] != mine:
                raise ValueError(f"replay buffer {key} mismatch: saved {state[key]}, here {mine}")
        n = int(state["size"])
        self._obs[:n] = state["obs"].numpy()
        self._actions[:n] = state["actions"].numpy()
        self._rewards[:n] = state["rewards"].numpy()
        self._next_obs[:n] = state["next_obs"].numpy()
        self._discounts[:n] = state["discounts"].numpy()
        self._position = int(state["position"])
        self._size = n
        self._rng.bit_generator.state = state["rng"]


class PrioritizedReplayBuffer(_RingStorage):
    """Proportional prioritised replay (Schaul et al. 2015) with stratified sampling.

    New transitions get the largest priority seen so far, so each is replayed at least once
    with high probability before its TD error is known. ``alpha = 0`` makes every priority 1,
    i.e. uniform sampling with all weights 1.
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        alpha: float = 0.6,
        eps: float = 1e-6,
        *,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(capacity, obs_dim, rng)
        self.alpha = alpha
        self.eps = eps
        self._tree = SumTree(capacity)
        self._max_priority = 1.0

    def add_batch(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        discounts: np.ndarray,
    ) -> np.ndarray:
        slots = super().add_batch(obs, actions, rewards, next_obs, discounts)
        self._tree.update(slots, self._max_priority)
        return slots

    def sample(self, batch_size: int, beta: float) -> Batch:
        """Draw one transition from each of ``batch_size`` equal slices of the priority mass.

        Weights are ``(N P(i)) ** -beta`` divided by their largest possible value over the
        stored transitions, ``(N p_min / total) ** -beta``; the ratio simplifies to
        ``(p_i / p_min) ** -beta``, so every weight lies in ``(0, 1]``.
        """
        self._check_nonempty()
        total = self._tree.total()
        values = (np.arange(batch_size) + self._rng.random(batch_size)) * (total / batch_size)
        values = np.minimum(values, np.nextafter(total, 0.0))
        # Before the ring wraps the slots past _size hold priority 0; rounding can still land
        # there, so clamp to the last stored slot.
        indices = np.minimum(self._tree.find_prefixsum(values), self._size - 1)
        weights = (self._tree.get(indices) / self._tree.min()) ** -beta
        return self._gather(indices, weights.astype(np.float32))

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Set ``p_i = (|td_i| + eps) ** alpha``; for repeated indices the last one wins."""
        td_errors = np.asarray(td_errors, dtype=np.float64)
        if not np.all(np.isfinite(td_errors)):
            raise ValueError("TD errors must be finite (did the loss diverge?)")
        priorities = (np.abs(td_errors) + self.eps) ** self.alpha
        self._tree.update(indices, priorities)
        self._max_priority = max(self._max_priority, float(priorities.max(initial=0.0)))

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state["priorities"] = torch.from_numpy(self._tree.get(np.arange(self._size)))
        state["max_priority"] = self._max_priority
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self._tree = SumTree(self.capacity)
        self._tree.update(np.arange(self._size), state["priorities"].numpy())
        self._max_priority = float(state["max_priority"])


class UniformReplayBuffer(_RingStorage):
    """Uniform replay with the prioritised buffer's interface (all weights are 1)."""

    def sample(self, batch_size: int, beta: float = 1.0) -> Batch:
        """Draw ``batch_size`` stored transitions uniformly with replacement; ``beta`` is unused."""
        self._check_nonempty()
        indices = self._rng.integers(0, self._size, size=batch_size)
        return self._gather(indices, np.ones(batch_size, dtype=np.float32))

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """No-op: uniform sampling keeps no priorities, so there is nothing to update."""
