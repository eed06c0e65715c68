"""Obstacle sensing: Gaussian position noise and a constant-velocity Kalman tracker.

The vessel knows its own state (GNSS + compass, assumed exact at these scales); what it sees of
the obstacles is their position plus zero-mean Gaussian noise of standard deviation
``noise_std_m`` per axis, drawn from each environment's own random state. With
``tracker="kalman"`` each obstacle is tracked by the constant-velocity Kalman filter that
``filterpy.kalman.KalmanFilter`` would run with

- state (x, y, vx, vy), transition over ``dt``: x += vx dt, y += vy dt;
- process noise: discrete white-noise acceleration (filterpy's ``Q_discrete_white_noise``,
  dim 2) of variance ``acceleration_std_m_s2 ** 2`` per axis; obstacles turn and give way with
  accelerations of the order of 0.5 m/s^2;
- measurement noise R = noise_std_m^2 I; initial state from the first measurement at rest,
  initial velocity uncertainty ``initial_speed_std_m_s``; filterpy's Joseph-form update.

Every matrix of that filter is block-diagonal in the two axes, so it is run as two (position,
velocity) filters per obstacle, written out elementwise for a batch of environments at once;
``tests/test_sensing.py`` checks it against filterpy itself.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

TRACKERS = ("none", "kalman")
"""Accepted tracker names."""


class ObstacleSensor:
    """Turns true obstacle positions (E, n, 2) into what each environment's vessel observes."""

    def __init__(
        self,
        noise_std_m: float,
        tracker: str,
        dt: float,
        envs: int,
        obstacles: int,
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
        variance = acceleration_std_m_s2**2
        # filterpy's Q_discrete_white_noise(dim=2, dt, var): G G^T var with G = (dt^2 / 2, dt).
        self._q = (0.25 * dt**4 * variance, 0.5 * dt**3 * variance, dt * dt * variance)
        self._r = max(self.noise_std_m, 1e-6) ** 2
        shape = (envs, obstacles, 2)  # the last axis: x and y, each its own filter
        self._position = np.zeros(shape)
        self._velocity = np.zeros(shape)
        self._p11, self._p12, self._p22 = np.zeros(shape), np.zeros(shape), np.zeros(shape)

    def measure(self, true_positions: np.ndarray, randoms: Sequence,
                active: np.ndarray | None = None) -> np.ndarray:
        """Noisy measurements (k, n, 2) of true positions (k, n, 2), one random state each;
        only the ``active`` rows (default all) draw noise."""
        measured = np.array(true_positions, dtype=float)
        if self.noise_std_m > 0.0:
            for i, random in enumerate(randoms):
                if active is None or active[i]:
                    measured[i] += random.normal(0.0, self.noise_std_m, size=measured[i].shape)
        return measured

    def reset(self, envs: Sequence[int], true_positions: np.ndarray,
              randoms: Sequence) -> np.ndarray:
        """Start new episodes in ``envs``; returns their first observed positions (k, n, 2)."""
        measured = self.measure(true_positions, randoms)
        if self.tracker == "kalman":
            self._position[envs] = measured
            self._velocity[envs] = 0.0
            self._p11[envs] = self._r
            self._p12[envs] = 0.0
            self._p22[envs] = self.initial_speed_std_m_s**2
        return measured

    def observe(self, true_positions: np.ndarray, randoms: Sequence,
                active: np.ndarray | None = None) -> np.ndarray:
        """Observed positions (E, n, 2) after one control step: raw or tracked. Environments
        not ``active`` (E,) draw no noise and keep their tracks as they are."""
        measured = self.measure(true_positions, randoms, active)
        if self.tracker == "none":
            return measured
        state = self._predicted_and_updated(measured)
        if active is not None:
            keep = ~active
            for new, old in zip(state, self._tracks(), strict=True):
                new[keep] = old[keep]
        self._position, self._velocity, self._p11, self._p12, self._p22 = state
        return self._position.copy()

    def _tracks(self) -> tuple[np.ndarray, ...]:
        return self._position, self._velocity, self._p11, self._p12, self._p22

    def _predicted_and_updated(self, measured: np.ndarray) -> tuple[np.ndarray, ...]:
        """The tracks after filterpy's ``predict()`` and ``update(measured)``."""
        dt, (q11, q12, q22), r = self.dt, self._q, self._r
        # predict: x = F x, P = F P F^T + Q
        p12_dt = self._p12 + dt * self._p22
        p11 = self._p11 + dt * self._p12 + dt * p12_dt + q11
        p12 = p12_dt + q12
        p22 = self._p22 + q22
        position = self._position + dt * self._velocity
        # update: K = P H^T / (H P H^T + R), x += K y, P = (I - K H) P (I - K H)^T + K R K^T
        innovation_variance = p11 + r
        k1, k2 = p11 / innovation_variance, p12 / innovation_variance
        residual = measured - position
        keep = 1.0 - k1
        return (position + k1 * residual, self._velocity + k2 * residual,
                keep * p11 * keep + k1 * r * k1, keep * (p12 - k2 * p11) + k1 * r * k2,
                k2 * p11 * k2 - k2 * p12 - k2 * p12 + p22 + k2 * r * k2)
