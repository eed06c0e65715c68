"""Obstacle sensing: Gaussian position noise and a constant-velocity Kalman tracker.

The vessel knows its own state (GNSS + compass, assumed exact at these scales); what it sees of
the obstacles is their position plus zero-mean Gaussian noise of standard deviation
``noise_std_m`` per axis, drawn from the task's random state. With ``tracker="kalman"`` one
`filterpy.kalman.KalmanFilter` per obstacle estimates position and velocity with a
constant-velocity model:

- state (x, y, vx, vy), transition over ``dt``: x += vx dt, y += vy dt;
- process noise: discrete white-noise acceleration (`Q_discrete_white_noise`) of variance
  ``acceleration_std_m_s2 ** 2`` per axis; obstacles turn and give way with accelerations of
  the order of 0.5 m/s^2;
- measurement noise R = noise_std_m^2 I; initial state from the first measurement, initial
  velocity uncertainty ``initial_speed_std_m_s``.
"""

from __future__ import annotations

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

TRACKERS = ("none", "kalman")
"""Accepted tracker names."""


class ObstacleSensor:
    """Turns true obstacle positions into what the vessel observes, step by step."""

    def __init__(
        self,
        noise_std_m: float,
        tracker: str,
        dt: float,
        acceleration_std_m_s2: float = 0.5,
        initial_speed_std_m_s: float = 1.0,
    ) -> None:
        if not (np.isfinite(noise_std_m) and noise_std_m >= 0):
            raise ValueError(f"sensor_noise_std must be >= 0 (m), got {noise_std_m!r}")
        if tracker not in TRACKERS:
            raise ValueError(f"unknown tracker {tracker!r}; valid trackers: {list(TRACKERS)}")
        self.noise_std_m = float(noise_std_m)
        self.tracker = tracker
        self.dt = dt
        self.acceleration_std_m_s2 = acceleration_std_m_s2
        self.initial_speed_std_m_s = initial_speed_std_m_s
        self._filters: list[KalmanFilter] = []

    def measure(self, true_positions: np.ndarray, random: np.random.RandomState) -> np.ndarray:
        """Noisy measurement (n, 2) of the true positions (n, 2)."""
        if self.noise_std_m == 0.0:
            return np.array(true_positions, dtype=float)
        return true_positions + random.normal(0.0, self.noise_std_m, size=true_positions.shape)

    def reset(self, true_positions: np.ndarray, random: np.random.RandomState) -> np.ndarray:
        """Start a new episode; returns the first observed positions (n, 2)."""
        measured = self.measure(true_positions, random)
        if self.tracker == "kalman":
            self._filters = [self._new_filter(z) for z in measured]
        return measured

    def observe(self, true_positions: np.ndarray, random: np.random.RandomState) -> np.ndarray:
        """Observed positions (n, 2) after one control step: raw or tracked."""
        measured = self.measure(true_positions, random)
        if self.tracker == "none":
            return measured
        estimates = np.empty_like(measured)
        for i, (kf, z) in enumerate(zip(self._filters, measured, strict=True)):
            kf.predict()
            kf.update(z)
            estimates[i] = kf.x[:2]
        return estimates

    def _new_filter(self, z: np.ndarray) -> KalmanFilter:
        dt = self.dt
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
        kf.H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)
        q = Q_discrete_white_noise(dim=2, dt=dt, var=self.acceleration_std_m_s2**2)
        kf.Q = np.zeros((4, 4))
        kf.Q[np.ix_([0, 2], [0, 2])] = q
        kf.Q[np.ix_([1, 3], [1, 3])] = q
        r = max(self.noise_std_m, 1e-6) ** 2
        kf.R = np.eye(2) * r
        kf.x = np.array([z[0], z[1], 0.0, 0.0])
        kf.P = np.diag([r, r, self.initial_speed_std_m_s**2, self.initial_speed_std_m_s**2])
        return kf
