"""Argument checks of `usv_mujoco.world.orca.step`: shapes, types and ranges, one clear error each.

Callers that build the arguments themselves may skip them (``check=False``; the traffic calls
the compiled `orca.new_velocity` directly and checks nothing); small arrays are checked in pure
Python, which is much faster than numpy's reductions on a handful of values.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike


class Agents(NamedTuple):
    """A crowd's agents for the kernels: (n, 2) positions (m), velocities (m/s), (n,) radii
    (m), largest speeds (m/s) and (n, 2) preferred velocities (m/s); or B crowds' (each with a
    leading B axis)."""

    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    max_speeds: np.ndarray
    pref_velocities: np.ndarray


class StepSettings(NamedTuple):
    """RVO2's settings of one agent's step for the kernels; for B crowds, ``time_horizon`` and
    ``responsibility`` hold (B, n) arrays (None: 0.5 each) and the kernels read each agent's."""

    time_step: float
    """Step length (s)."""
    time_horizon: float
    """ORCA time horizon (s)."""
    neighbor_dist: float
    """Only agents closer than this are neighbours (m)."""
    max_neighbors: int
    """At most this many neighbours."""
    responsibility: float
    """The share of each avoidance the agent takes (RVO2: 0.5)."""


def _arr(name: str, value: ArrayLike, desc: str) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64:  # fast path
        return value
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be a real-valued array of shape {desc}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real-valued array of shape {desc}") from exc
    return arr


def _values(name: str, arr: np.ndarray, minimum: float | None, strict: bool,
            maximum: float | None = None) -> None:
    """Raise unless every value is finite and within [minimum, maximum] (strict: > minimum).

    Small arrays (a single environment) are checked in pure Python, which is much faster than
    numpy's reductions on a handful of values; large ones with one min and one max (both
    propagate NaN, and show an inf).
    """
    if not arr.size:
        return
    if arr.size <= 64:
        values = arr.ravel().tolist()
        if not all(map(math.isfinite, values)):
            raise ValueError(f"{name} must contain only finite values (no NaN or inf)")
        low, high = min(values), max(values)
    else:
        low, high = float(arr.min()), float(arr.max())
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ValueError(f"{name} must contain only finite values (no NaN or inf)")
    if minimum is not None and (low < minimum or (strict and low == minimum)):
        op = ">" if strict else ">="
        raise ValueError(f"{name} must be {op} {minimum:g}, got a value of {low!r}")
    if maximum is not None and high > maximum:
        raise ValueError(f"{name} must be <= {maximum:g}, got a value of {high!r}")


def _per_agent(name: str, value: ArrayLike, b: int, n: int, minimum: float, strict: bool,
               maximum: float | None = None, scalar_ok: bool = False) -> np.ndarray | float:
    desc = f"(n,) = ({n},) or (B, n) = ({b}, {n})"
    if scalar_ok:
        desc = "(), " + desc
    arr = _arr(name, value, desc)
    if arr.ndim == 0 and scalar_ok:
        _values(name, arr, minimum, strict, maximum)
        return float(arr)
    if arr.shape not in ((n,), (b, n)):
        raise ValueError(f"{name} must have shape {desc}, got shape {arr.shape}")
    _values(name, arr, minimum, strict, maximum)
    return arr


def _scalar(name: str, value: object, minimum: float, strict: bool) -> float:
    if type(value) is not float and type(value) is not int:  # fast path for the usual types
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value[()]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise ValueError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {x!r}")
    if x < minimum or (strict and x == minimum):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {x!r}")
    return x


def _integer(name: str, value: object) -> int:
    if type(value) is int and value >= 0:  # fast path
        return value
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    ok = not isinstance(value, (bool, np.bool_)) and isinstance(value, numbers.Real)
    if ok and not isinstance(value, numbers.Integral):
        ok = np.isfinite(float(value)) and float(value).is_integer()
    if not ok or int(value) < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


def validate(crowds, settings, agents):
    """The checked arrays and numbers of `orca.step`'s ``crowds`` (`orca.Crowds`),
    ``settings`` (`orca.OrcaSettings`) and ``agents``: the `Agents` of the B crowds, their
    `StepSettings` (``time_horizon`` as given, ``responsibility`` the responsibilities or None)
    and the agents' indices (None: all)."""
    pos = _arr("positions", crowds.positions, "(B, n, 2)")
    if pos.ndim != 3 or pos.shape[2] != 2:
        raise ValueError(f"positions must have shape (B, n, 2), got shape {pos.shape}")
    b, n = pos.shape[:2]
    _values("positions", pos, None, False)
    out = [pos]
    for name, value in (("velocities", crowds.velocities),
                        ("pref_velocities", crowds.pref_velocities)):
        arr = _arr(name, value, f"(B, n, 2) = ({b}, {n}, 2)")
        if arr.shape != pos.shape:
            raise ValueError(f"{name} must have shape (B, n, 2) = ({b}, {n}, 2), "
                             f"got shape {arr.shape}")
        _values(name, arr, None, False)
        out.append(arr)
    vel, pref = out[1], out[2]
    rad = _per_agent("radii", crowds.radii, b, n, 0.0, False)
    vmax = _per_agent("max_speeds", crowds.max_speeds, b, n, 0.0, False)
    dt = _scalar("time_step", settings.time_step, 0.0, True)
    tau = _per_agent("time_horizon", settings.time_horizon, b, n, 0.0, True, scalar_ok=True)
    ndist = _scalar("neighbor_dist", settings.neighbor_dist, 0.0, False)
    k = _integer("max_neighbors", settings.max_neighbors)
    shares = settings.responsibilities
    if shares is not None:
        shares = _per_agent("responsibilities", shares, b, n, 0.0, True, maximum=1.0)
    if agents is not None:
        agents = _agents(agents, n)
    return Agents(pos, vel, rad, vmax, pref), StepSettings(dt, tau, ndist, k, shares), agents


def _agents(agents: object, n: int) -> tuple[int, ...]:
    if type(agents) is tuple and all(type(a) is int and 0 <= a < n for a in agents):
        return agents  # fast path
    if isinstance(agents, numbers.Integral) and not isinstance(agents, (bool, np.bool_)):
        items = [agents]
    else:
        try:
            arr = np.asarray(agents)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"agents must be None or a sequence of agent indices, "
                             f"got {agents!r}") from exc
        if arr.ndim > 1 or (arr.size and arr.dtype.kind not in "iu"):
            raise ValueError(f"agents must be None or a sequence of agent indices, "
                             f"got {agents!r}")
        items = arr.reshape(-1).tolist()
    for a in items:
        if not 0 <= int(a) < n:
            raise ValueError(f"agents must be indices in [0, {n}), got {a!r}")
    return tuple(int(a) for a in items)
