"""Experience replay: a sum tree (compiled, numba) and prioritised / uniform ring buffers.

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
from numba import njit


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
        self._sum = np.zeros(2 * self._leaves, dtype=np.float64)
        self._min = np.full(2 * self._leaves, np.inf, dtype=np.float64)

    def update(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set leaf ``indices[j]`` to ``priorities[j]``; a repeated index keeps its last value."""
        indices = np.ascontiguousarray(indices, dtype=np.int64).ravel()
        if indices.size == 0:
            return
        priorities = np.ascontiguousarray(np.broadcast_to(
            np.asarray(priorities, dtype=np.float64), indices.shape))
        self._check(indices.min(), indices.max(), priorities.min(), priorities.max())
        _set_leaves(self._sum, self._min, self._leaves, indices, priorities)

    def set(self, index: int, priority: float) -> None:
        """`update` of one leaf (the per-environment-step path, without arrays)."""
        self._check(index, index, priority, priority)
        _set_leaf(self._sum, self._min, index + self._leaves, float(priority))

    def _check(self, low_index: int, high_index: int, low: float, high: float) -> None:
        if low_index < 0 or high_index >= self.capacity:
            raise IndexError(f"leaf indices must lie in [0, {self.capacity})")
        if not 0.0 <= low <= high < np.inf:  # also rejects NaN
            raise ValueError("priorities must be finite and non-negative")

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
        ``O(len(values) * log capacity)``: each value descends the tree, in compiled code.
        Results are clamped to ``[0, capacity)`` so rounding at the top end can never return a
        padding leaf.
        """
        values = np.array(values, dtype=np.float64).ravel()
        return _find_prefixsum(self._sum, self._leaves, self._depth, values, self.capacity)


@njit(cache=True)
def _set_leaves(sums: np.ndarray, mins: np.ndarray, leaves: int, indices: np.ndarray,
                priorities: np.ndarray) -> None:
    """Write each leaf in turn and recompute its path to the root from the children. A node's
    last recomputation comes after every leaf below it is final, so each node ends as the sum
    (and min) of its children's final values: what a level-by-level pass computes, bit for bit,
    and a repeated index keeps its last value."""
    for j in range(len(indices)):
        _set_leaf(sums, mins, indices[j] + leaves, priorities[j])


@njit(cache=True)
def _set_leaf(sums: np.ndarray, mins: np.ndarray, node: int, priority: float) -> None:
    """Write leaf node ``node`` and recompute its path to the root."""
    sums[node] = priority
    mins[node] = priority
    node >>= 1
    while node >= 1:
        sums[node] = sums[2 * node] + sums[2 * node + 1]
        mins[node] = min(mins[2 * node], mins[2 * node + 1])
        node >>= 1


@njit(cache=True)
def _find_prefixsum(sums: np.ndarray, leaves: int, depth: int, values: np.ndarray,
                    capacity: int) -> np.ndarray:
    """Each value's descent from the root: right (subtracting the left sum) when it is at
    least the left child's sum, else left."""
    out = np.empty(len(values), dtype=np.int64)
    for j in range(len(values)):
        value, node = values[j], 1
        for _ in range(depth):
            left = 2 * node
            if value >= sums[left]:
                value -= sums[left]
                node = left + 1
            else:
                node = left
        out[j] = min(node - leaves, capacity - 1)
    return out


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
        self._store_one(obs, action, reward, next_obs, discount)

    def _store_one(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray,
                   discount: float) -> int:
        """`add_batch` of one transition, without the arrays of a batch; returns its slot."""
        slot = self._position
        self._obs[slot] = obs
        self._actions[slot] = action
        self._rewards[slot] = reward
        self._next_obs[slot] = next_obs
        self._discounts[slot] = discount
        self._position = (slot + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)
        return slot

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

    def add(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, discount: float
    ) -> None:
        """Store one transition at the largest priority seen so far."""
        self._tree.set(self._store_one(obs, action, reward, next_obs, discount),
                       self._max_priority)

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
