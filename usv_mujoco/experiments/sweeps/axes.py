"""Sweep axes and points: which vessel coefficients (and the current) a sweep varies, and how.

An axis is a parameter path with its values: ``mass=0.5x,1x,2x`` (multipliers of the base
value), ``added_mass.sway=0,41`` (absolute values), ``current=0,0.1,0.2`` (current speed, m/s).
The points are the full grid of the axes or, one at a time, each axis varied alone with the
others at their base values.

Paths: every scalar of `VesselParams.paths()`, every component of a triple (``added_mass.yaw``)
and ``current``. A whole triple (``added_mass``) is rejected: it is three parameters, and the
tidy CSV holds one absolute value per swept column.

The current flows east (+x, from the west). The scenes' route runs south to north, so this is
a cross-current: it sets the vessel sideways, towards the obstacles' lanes, and the autopilot
has to crab; a current along the route would only change the speed over ground.

The weather axes (`WEATHER_AXES`): ``wind_speed`` (m/s, a `WindField` with the variants'
gusts), ``wind_direction`` (deg, where it blows, counter-clockwise from east; base 0: abeam
of the route), and a JONSWAP sea (`SeaState`, gamma 3.3, cos-2s spreading s = 1):
``wave_height`` (Hs, m), ``wave_period`` (Tp, s; base 2.83 s, the storm variant's) and
``wave_direction`` (deg, where the waves travel; base 0). A point with any wind axis has a
wind, one with any wave axis a sea; each episode draws its gusts and phases from its seed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from collections.abc import Sequence

from usv_mujoco.suite import constants
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.waves import SeaState
from usv_mujoco.vessel.wind import WindField

CURRENT = "current"
"""Axis path of the current speed (m/s)."""
CURRENT_DIRECTION = (1.0, 0.0)
"""Unit vector (east, north) of the current: flowing east, across the south-to-north route."""
WIND_SPEED, WIND_DIRECTION = "wind_speed", "wind_direction"
WAVE_HEIGHT, WAVE_PERIOD, WAVE_DIRECTION = "wave_height", "wave_period", "wave_direction"
WIND_AXES = (WIND_SPEED, WIND_DIRECTION)
"""The axes that give a point a wind."""
WAVE_AXES = (WAVE_HEIGHT, WAVE_PERIOD, WAVE_DIRECTION)
"""The axes that give a point a sea."""
WEATHER_AXES = {WIND_SPEED: 0.0, WIND_DIRECTION: 0.0, WAVE_HEIGHT: 0.0,
                WAVE_PERIOD: 2.0 * math.pi / constants.SEA_STATE_3[1], WAVE_DIRECTION: 0.0}
"""The weather axis paths and their base values (m/s, deg, m, s, deg)."""
ENVIRONMENT_AXES = (CURRENT, *WEATHER_AXES)
"""Axes that set the water and the air, not the vessel: absolute values only."""
_MAX_NAME = 120


def axis_paths() -> tuple[str, ...]:
    """Every path an axis may sweep: VesselParams scalars, triple components, `ENVIRONMENT_AXES`."""
    return (*(p for p in VesselParams.paths() if p not in _triple_names()), *ENVIRONMENT_AXES)


def _triple_names() -> frozenset[str]:
    return frozenset(p.split(".")[0] for p in VesselParams.paths() if "." in p)


def axis_error(problem: str) -> ValueError:
    return ValueError(
        f"{problem}; an axis is PATH=V1,V2,... with absolute values or multipliers of the base "
        f"value like 0.5x; valid paths: {list(axis_paths())}"
    )


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter with its absolute values."""

    path: str
    """Parameter path: a `VesselParams` path or ``current``."""
    values: tuple[float, ...]
    """Absolute values swept, in the order given (SI units; current speed in m/s)."""
    base: float
    """Value of the path on the base vessel (0 for the current)."""

    @classmethod
    def parse(cls, text: str, base: VesselParams) -> Axis:
        """An axis from ``PATH=V1,V2,...``; ``Vx`` multiplies the base value."""
        path, sep, listed = text.partition("=")
        path = path.strip()
        if not sep or not path:
            raise axis_error(f"axis {text!r} has no PATH=")
        if path in _triple_names():
            components = [p for p in VesselParams.paths() if p.startswith(f"{path}.")]
            raise axis_error(
                f"axis path {path!r} is a whole triple; sweep its components one by one "
                f"({', '.join(components)})"
            )
        if path not in axis_paths():
            raise axis_error(f"unknown axis path {path!r}")
        base_value = (0.0 if path == CURRENT else WEATHER_AXES[path] if path in WEATHER_AXES
                      else float(base.get(path)))
        tokens = [t.strip() for t in listed.split(",")]
        if not listed.strip() or any(not t for t in tokens):
            raise axis_error(f"axis {path} has an empty value in {listed!r}")
        values = tuple(_axis_value(path, token, base_value, base) for token in tokens)
        if len(set(values)) != len(values):
            raise axis_error(f"axis {path} repeats a value: {listed!r}")
        return cls(path, values, base_value)


def _axis_value(path: str, token: str, base_value: float, base: VesselParams) -> float:
    relative = token.lower().endswith("x")
    try:
        number = float(token[:-1] if relative else token)
    except ValueError:
        raise axis_error(f"axis {path}: {token!r} is neither a number nor a multiplier") from None
    if not math.isfinite(number) or number < 0:
        raise axis_error(f"axis {path}: {token!r} must be finite and >= 0")
    if relative and path in ENVIRONMENT_AXES:
        raise axis_error(f"axis {path}: give absolute values, not multipliers ({token!r})")
    if path == WAVE_PERIOD and number == 0:
        raise axis_error(f"axis {path}: the peak period must be > 0 s, got {token!r}")
    if relative and base_value == 0.0:
        raise axis_error(f"axis {path}: the base value is 0, so {token!r} would be 0; give "
                          "absolute values")
    value = number * base_value if relative else number
    if path not in ENVIRONMENT_AXES:
        try:
            base.replace({path: value})
        except ValueError as err:
            raise axis_error(f"axis {path}: {token!r} gives an invalid vessel ({err})") from None
    return value


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of a sweep: an absolute value for every swept path."""

    values: tuple[tuple[str, float], ...]
    """(path, absolute value) of every axis, in axis order."""

    @property
    def label(self) -> str:
        """The point's values, e.g. ``mass=5.0 current=0.2``."""
        return " ".join(f"{path}={value!r}" for path, value in self.values)

    @property
    def name(self) -> str:
        """File-name stem, e.g. ``mass=5.0_current=0.2``; long ones are cut and hashed."""
        name = self.label.replace(" ", "_")
        if len(name) <= _MAX_NAME:
            return name
        digest = hashlib.sha256(name.encode()).hexdigest()[:16]
        return f"{name[:_MAX_NAME - 17]}~{digest}"

    def vessel(self, base: VesselParams) -> VesselParams:
        """The base vessel with this point's parameters."""
        return base.replace({p: v for p, v in self.values if p not in ENVIRONMENT_AXES})

    def current(self) -> tuple[float, float] | None:
        """The (east, north) current in m/s, or None when the current is not swept."""
        speeds = [v for p, v in self.values if p == CURRENT]
        if not speeds:
            return None
        return (speeds[0] * CURRENT_DIRECTION[0], speeds[0] * CURRENT_DIRECTION[1])

    def weather(self) -> dict[str, WindField | SeaState]:
        """The task's ``wind`` and ``waves`` at this point: a wind where a wind axis is swept,
        a sea where a wave axis is (the others at their base values)."""
        values = {**WEATHER_AXES, **{p: v for p, v in self.values if p in WEATHER_AXES}}
        swept = {p for p, _ in self.values}
        out: dict[str, WindField | SeaState] = {}
        if swept & set(WIND_AXES):
            out["wind"] = WindField(values[WIND_SPEED], math.radians(values[WIND_DIRECTION]),
                                    gust_components=constants.WEATHER_COMPONENTS)
        if swept & set(WAVE_AXES):
            out["waves"] = SeaState(
                7, (values[WAVE_HEIGHT], 2.0 * math.pi / values[WAVE_PERIOD], 3.3),
                direction=math.radians(values[WAVE_DIRECTION]), spreading=1,
                components=constants.WEATHER_COMPONENTS)
        return out


def expand(axes: Sequence[Axis], one_at_a_time: bool = False) -> list[Point]:
    """The points of a sweep: the full grid, or each axis varied alone around the base."""
    if one_at_a_time:
        combos = []
        for i, axis in enumerate(axes):
            for value in axis.values:
                combos.append(tuple(value if j == i else a.base for j, a in enumerate(axes)))
        combos = list(dict.fromkeys(combos))  # the base point once, though several axes hold it
    else:
        combos = list(itertools.product(*(a.values for a in axes)))
    return [Point(tuple(zip((a.path for a in axes), combo, strict=True))) for combo in combos]


