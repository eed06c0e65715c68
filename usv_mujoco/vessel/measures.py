"""Summary figures of a manoeuvre's sampled time series, as Fossen's PVS reference defines them.

The definitions of ``tests/data/README.md`` (the PythonVehicleSimulator Otter reference), for
series of one point of the hull (its centre of gravity or its body origin), crossing times by
linear interpolation between samples:

- steady speed: mean of sqrt(u^2 + v^2) over the last 10 s (straight runs) or 20 s (turns);
- time to 90% speed: first time sqrt(u^2 + v^2) reaches 0.9 x the steady speed;
- steady yaw rate: mean r over the last 20 s; time to 90% yaw rate: first time r reaches
  0.9 x the steady yaw rate;
- turning diameter: least-squares (Kasa) circle fitted to the path over the last full turn
  (the samples within the last 2 pi of heading change);
- drift angle: atan2 of the mean v and the mean u over the last 20 s;
- stopping: the time at which sqrt(u^2 + v^2) first drops below 0.1 m/s, and the path length
  from t = 0 to that time.
"""

from __future__ import annotations

import math

import numpy as np

KINDS = ("straight", "turn", "stop")
"""Manoeuvre kinds: straight run (from rest), steady turn, stop (from speed)."""
STOPPED_SPEED_M_S = 0.1
"""Below this speed the vessel counts as stopped (m/s)."""


def first_crossing(t: np.ndarray, y: np.ndarray, level: float, rising: bool = True) -> float:
    """First time ``y`` reaches ``level`` (>= when rising, < when falling), interpolated
    linearly between samples; NaN when it never does."""
    hit = y >= level if rising else y < level
    i = int(np.argmax(hit))
    if not hit[i]:
        return math.nan
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def kasa_diameter(x: np.ndarray, y: np.ndarray) -> float:
    """Diameter of the least-squares (Kasa) circle x^2 + y^2 + a x + b y + c = 0 (m)."""
    design = np.column_stack([x, y, np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(design, -(x * x + y * y), rcond=None)
    return 2.0 * math.sqrt(a * a / 4.0 + b * b / 4.0 - c)


def summary_figures(kind: str, t, x, y, psi, u, v, r) -> dict[str, float]:
    """The reference's figures of a ``kind`` manoeuvre from one point's sampled series."""
    if kind not in KINDS:
        raise ValueError(f"unknown manoeuvre kind {kind!r}; valid kinds: {list(KINDS)}")
    t, x, y, psi, u, v, r = (np.asarray(a, dtype=float) for a in (t, x, y, psi, u, v, r))
    speed = np.hypot(u, v)
    out = {"initial_speed_m_s": float(speed[0])}
    if kind == "stop":
        stop = first_crossing(t, speed, STOPPED_SPEED_M_S, rising=False)
        segments = np.hypot(np.diff(x), np.diff(y))
        i = int(np.searchsorted(t, stop))  # t[i - 1] < stop <= t[i]
        fraction = (stop - t[i - 1]) / (t[i] - t[i - 1])
        out.update(stop_time_s=stop, final_speed_m_s=float(speed[-1]),
                   stop_distance_m=float(segments[: i - 1].sum() + fraction * segments[i - 1]))
        return out
    window = t >= t[-1] - (10.0 if kind == "straight" else 20.0) - 1e-9
    out["steady_speed_m_s"] = float(speed[window].mean())
    if kind == "straight":
        out["steady_surge_m_s"] = float(u[window].mean())
        out["t90_speed_s"] = first_crossing(t, speed, 0.9 * out["steady_speed_m_s"])
        return out
    rate = float(r[window].mean())
    last_turn = np.abs(psi - psi[-1]) <= 2.0 * math.pi
    out.update(
        steady_yaw_rate_rad_s=rate,
        t90_yaw_rate_s=first_crossing(t, r, 0.9 * rate),
        turning_diameter_m=kasa_diameter(x[last_turn], y[last_turn]),
        steady_drift_angle_deg=math.degrees(math.atan2(v[window].mean(), u[window].mean())),
    )
    return out
