"""Hyper-parameters of the DQN family, importable without torch (for registries and CLIs)."""

from __future__ import annotations

from dataclasses import dataclass

LOSSES = ("huber", "squared")
"""Values of `DQNConfig.loss`."""


@dataclass(frozen=True)
class DQNConfig:
    """Hyper-parameters of ``DQNAgent``. Step counts are environment steps unless noted."""

    learning_rate: float = 5e-4
    """Adam step size."""
    batch_size: int = 256
    """Transitions per gradient update."""
    gamma: float = 0.99
    """Discount factor applied on top of the environment's per-step discount."""
    hidden_sizes: tuple[int, ...] = (64, 64, 32)
    """Widths of the ReLU hidden layers."""
    buffer_capacity: int = 100_000
    """Replay buffer size; the oldest transitions are overwritten first."""
    learning_starts: int = 1_000
    """Environment steps collected before the first gradient update."""
    train_frequency: int = 1
    """Environment steps per gradient update."""
    target_update_interval: int = 500
    """Gradient updates between target-network updates."""
    tau: float = 1.0
    """Target update ``target <- tau * online + (1 - tau) * target``. The default 1.0 is the
    periodic hard copy of the DQN and double-DQN papers, which the paper reproduced here
    follows; for Polyak averaging use e.g. ``tau=0.005, target_update_interval=1``."""
    epsilon_start: float = 1.0
    """Exploration rate at step 0."""
    epsilon_end: float = 0.05
    """Exploration rate after the linear decay."""
    epsilon_decay_steps: int = 10_000
    """Environment steps over which epsilon decays linearly from start to end."""
    prioritized: bool = True
    """Prioritised (True) or uniform (False) replay."""
    per_alpha: float = 0.6
    """Priority exponent: 0 is uniform sampling, 1 fully proportional to |TD error|."""
    per_beta_start: float = 0.4
    """Initial importance-sampling exponent, annealed linearly to 1."""
    beta_anneal_steps: int = 100_000
    """Environment steps over which beta reaches 1 (full bias correction)."""
    per_eps: float = 1e-6
    """Added to |TD error| so that no transition gets zero priority."""
    dueling: bool = False
    """Use the dueling head ``Q = V + A - mean A``."""
    double: bool = True
    """Double-DQN target (online argmax, target evaluation); False gives the plain max."""
    max_grad_norm: float = 10.0
    """Global gradient-norm clip."""
    huber_delta: float = 1.0
    """Huber loss threshold between the quadratic and linear regimes (with ``loss="huber"``)."""
    loss: str = "huber"
    """The TD loss: ``"huber"`` (quadratic within ``huber_delta``, linear beyond), or
    ``"squared"``, the squared TD error of the DQN paper's L_i(theta_i) (`LOSSES`)."""
    seed: int = 0
    """Seeds weight initialisation, exploration and replay sampling."""

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise ValueError(f"unknown loss {self.loss!r}; valid losses: {list(LOSSES)}")
