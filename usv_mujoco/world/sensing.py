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
velocity) filters per obstacle, written out in the compiled `kalman_update` (one filter; the
scenes call it inside their compiled step); ``tests/test_sensing.py`` checks it against
filterpy itself. The noise is drawn in Python, from each environment's
``numpy.random.RandomState``, so the random streams are numpy's own.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

TRACKERS = ("none", "kalman")
"""Accepted tracker names."""

TRACK = np.dtype([("position", "f8"), ("velocity", "f8"), ("p11", "f8"), ("p12", "f8"),
                  ("p22", "f8")])
"""One axis of one obstacle's track: state (position m, velocity m/s) and covariance P."""
TRACKER = np.dtype([("kalman", "b1"), ("dt", "f8"), ("q11", "f8"), ("q12", "f8"),
                    ("q22", "f8"), ("r", "f8"), ("initial_speed_variance", "f8")])
"""A sensor for the kernels: whether it tracks, the step (s), the process noise Q (per axis),
the measurement variance R (m^2) and the initial velocity variance ((m/s)^2)."""


@njit(cache=True)
def kalman_update(tracker, track, measured: float) -> None:
    """filterpy's ``predict()`` then ``update(measured)`` of one axis's `TRACK`, in place."""
    dt, r = tracker.dt, tracker.r
    # predict: x = F x, P = F P F^T + Q
    p12_dt = track.p12 + dt * track.p22
    p11 = track.p11 + dt * track.p12 + dt * p12_dt + tracker.q11
    p12 = p12_dt + tracker.q12
    p22 = track.p22 + tracker.q22
    position = track.position + dt * track.velocity
    # update: K = P H^T / (H P H^T + R), x += K y, P = (I - K H) P (I - K H)^T + K R K^T
    innovation_variance = p11 + r
    k1, k2 = p11 / innovation_variance, p12 / innovation_variance
    residual = measured - position
    keep = 1.0 - k1
    track.position = position + k1 * residual
    track.velocity = track.velocity + k2 * residual
    track.p11 = keep * p11 * keep + k1 * r * k1
    track.p12 = keep * (p12 - k2 * p11) + k1 * r * k2
    track.p22 = k2 * p11 * k2 - k2 * p12 - k2 * p12 + p22 + k2 * r * k2


@njit(cache=True)
def start_tracks(tracker, tracks, measured) -> None:
    """Start one environment's (n, 2) `TRACK` filters at rest at its first ``measured``
    positions (n, 2), as filterpy's filter is initialised."""
    for k in range(measured.shape[0]):
        for axis in range(2):
            track = tracks[k, axis]
            track.position = measured[k, axis]
            track.velocity = 0.0
            track.p11, track.p12 = tracker.r, 0.0
            track.p22 = tracker.initial_speed_variance


@njit(cache=True)
def _start_all(tracker, tracks, envs, measured) -> None:
    for j in range(len(envs)):
        start_tracks(tracker, tracks[envs[j]], measured[j])


@njit(cache=True)
def sense(tracker, tracks, true_positions, noise, observed) -> None:
    """What one environment's vessel observes of its obstacles ((n, 2) true positions plus
    ``noise``), raw or through its (n, 2) `TRACK` filters, into ``observed`` (n, 2)."""
    for k in range(true_positions.shape[0]):
        for axis in range(2):
            measured = true_positions[k, axis] + noise[k, axis]
            if tracker.kalman:
                kalman_update(tracker, tracks[k, axis], measured)
                observed[k, axis] = tracks[k, axis].position
            else:
                observed[k, axis] = measured


@njit(cache=True)
def _sense_all(tracker, tracks, true_positions, noise, active, observed) -> None:
    for e in range(len(tracks)):
        if active[e]:
            sense(tracker, tracks[e], true_positions[e], noise[e], observed[e])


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
        self.record = np.zeros(1, TRACKER)
        """The `TRACKER` record of this sensor."""
        self.record[0] = (tracker == "kalman", dt, 0.25 * dt**4 * variance,
                          0.5 * dt**3 * variance, dt * dt * variance,
                          max(self.noise_std_m, 1e-6) ** 2, initial_speed_std_m_s**2)
        self.tracks = np.zeros((envs, obstacles, 2), TRACK)
        """Each environment's obstacles' tracks (E, n, 2), one per axis."""
        self.noise = np.zeros((envs, obstacles, 2))
        """The noise (E, n, 2) of the latest measurement (m)."""

    def draw_noise(self, randoms: Sequence, active: np.ndarray | None = None,
                   rows: range | None = None) -> np.ndarray:
        """Draw the next measurement's noise into `noise` for the ``active`` rows (default all)
        among ``rows`` (default every one), from ``randoms[i]`` for row i; returns it."""
        if self.noise_std_m > 0.0:
            for i in range(len(randoms)) if rows is None else rows:
                if active is None or active[i]:
                    self.noise[i] = randoms[i].normal(0.0, self.noise_std_m,
                                                      size=self.noise[i].shape)
        return self.noise

    def measure_first(self, true_positions: np.ndarray, randoms: Sequence) -> np.ndarray:
        """The first measurements (k, n, 2) of new episodes' true positions (k, n, 2), one
        random state each."""
        measured = np.array(true_positions, dtype=float)
        if self.noise_std_m > 0.0:
            for i, random in enumerate(randoms):
                measured[i] += random.normal(0.0, self.noise_std_m, size=measured[i].shape)
        return measured

    def reset(self, envs: Sequence[int], true_positions: np.ndarray,
              randoms: Sequence) -> np.ndarray:
        """Start new episodes in ``envs``; returns their first observed positions (k, n, 2)."""
        measured = self.measure_first(true_positions, randoms)
        if self.tracker == "kalman":
            _start_all(self.record[0], self.tracks, np.asarray(envs, np.int64), measured)
        return measured

    def observe(self, true_positions: np.ndarray, randoms: Sequence,
                active: np.ndarray | None = None) -> np.ndarray:
        """Observed positions (E, n, 2) after one control step: raw or tracked. Environments
        not ``active`` (E,) draw no noise and keep their tracks as they are (their rows of the
        result are meaningless)."""
        active = np.ones(len(self.tracks), bool) if active is None else active
        noise = self.draw_noise(randoms, active)
        observed = np.zeros(self.noise.shape)
        _sense_all(self.record[0], self.tracks, np.asarray(true_positions, float), noise,
                   active, observed)
        return observed
