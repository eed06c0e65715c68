"""Vessel coefficients for Fossen's 3-DOF maneuvering model, in SI units.

`VesselParams` is the single source of truth for every hydrodynamic and thruster coefficient;
sweeps address its fields by dotted path (``"linear_damping.sway"``). All coefficients are
positive magnitudes: ``added_mass[0] = -X_udot``, ``linear_damping[0] = -X_u`` and so on.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

GRAVITY_M_S2 = 9.81
"""Standard gravity (m/s^2), as used by Fossen's Otter model."""

WATER_DENSITY_KG_M3 = 1025.0
"""Sea-water density (kg/m^3)."""

AXES = ("surge", "sway", "yaw")
"""Names of the three components of every per-axis coefficient, in order."""

_TRIPLES = ("added_mass", "linear_damping", "quadratic_damping")
_SCALARS = (
    "mass",
    "yaw_inertia",
    "thruster_lever_arm",
    "max_thrust_forward",
    "max_thrust_reverse",
    "thruster_time_constant",
    "hull_radius",
)
_MAY_BE_ZERO = frozenset(_TRIPLES) | {"max_thrust_reverse"}


@dataclasses.dataclass(frozen=True)
class VesselParams:
    """Rigid-body, hydrodynamic and thruster coefficients of one vessel (SI units)."""

    mass: float
    """Rigid-body mass m (kg)."""
    yaw_inertia: float
    """Rigid-body yaw moment of inertia I_z about the centre of gravity (kg m^2)."""
    added_mass: tuple[float, float, float]
    """Added mass (-X_udot kg, -Y_vdot kg, -N_rdot kg m^2)."""
    linear_damping: tuple[float, float, float]
    """Linear damping (-X_u N s/m, -Y_v N s/m, -N_r N m s/rad)."""
    quadratic_damping: tuple[float, float, float]
    """Quadratic damping (-X_|u|u N s^2/m^2, -Y_|v|v N s^2/m^2, -N_|r|r N m s^2/rad^2)."""
    thruster_lever_arm: float
    """Half the distance between the two stern thrusters (m)."""
    max_thrust_forward: float
    """Largest forward thrust of one thruster (N)."""
    max_thrust_reverse: float
    """Largest reverse thrust of one thruster, as a positive magnitude (N)."""
    thruster_time_constant: float
    """Time constant of each thruster's first-order lag (s)."""
    hull_radius: float
    """Collision radius of the hull (m)."""

    def __post_init__(self) -> None:
        for name in _TRIPLES:
            value = getattr(self, name)
            try:
                triple = tuple(float(x) for x in value)
            except TypeError as err:
                raise ValueError(
                    f"VesselParams.{name} must be a sequence of 3 numbers (surge, sway, yaw), "
                    f"got {value!r}"
                ) from err
            if len(triple) != 3:
                raise ValueError(
                    f"VesselParams.{name} must have 3 entries (surge, sway, yaw), "
                    f"got {len(triple)}: {value!r}"
                )
            for axis, x in zip(AXES, triple, strict=True):
                _check_magnitude(f"{name}.{axis}", x, may_be_zero=True)
            object.__setattr__(self, name, triple)
        for name in _SCALARS:
            value = getattr(self, name)
            try:
                x = float(value)
            except (TypeError, ValueError) as err:
                raise ValueError(f"VesselParams.{name} must be a number, got {value!r}") from err
            _check_magnitude(name, x, may_be_zero=name in _MAY_BE_ZERO)
            object.__setattr__(self, name, x)

    @classmethod
    def preset(cls, name: str = "paper") -> VesselParams:
        """A named vessel: ``"paper"`` (default, 1 m hull) or ``"otter"`` (Maritime Robotics)."""
        try:
            factory = _PRESETS[name]
        except KeyError:
            raise ValueError(
                f"unknown vessel preset {name!r}; valid presets: {sorted(_PRESETS)}"
            ) from None
        return factory()

    @staticmethod
    def presets() -> tuple[str, ...]:
        """Names accepted by `preset`."""
        return tuple(sorted(_PRESETS))

    @staticmethod
    def paths() -> tuple[str, ...]:
        """Every dotted parameter path accepted by `replace` and `get`."""
        out: list[str] = []
        for field in dataclasses.fields(VesselParams):
            if field.name in _TRIPLES:
                out.extend(f"{field.name}.{axis}" for axis in AXES)
            out.append(field.name)
        return tuple(out)

    def get(self, path: str) -> Any:
        """The value at a dotted path such as ``"linear_damping.sway"`` or ``"mass"``."""
        field, axis = _split_path(path)
        value = getattr(self, field)
        return value if axis is None else value[AXES.index(axis)]

    def replace(self, changes: Mapping[str, Any] | None = None, **kwargs: Any) -> VesselParams:
        """A copy with fields changed; keys may be dotted paths (``"added_mass.sway"``)."""
        merged = dict(changes or {})
        merged.update(kwargs)
        updates: dict[str, Any] = {}
        for path, value in merged.items():
            field, axis = _split_path(path)
            if axis is None:
                updates[field] = value
            else:
                current = list(updates.get(field, getattr(self, field)))
                current[AXES.index(axis)] = value
                updates[field] = tuple(current)
        return dataclasses.replace(self, **updates)

    @property
    def inertia_matrix_diagonal(self) -> tuple[float, float, float]:
        """Diagonal of M_RB + M_A: (m - X_udot, m - Y_vdot, I_z - N_rdot)."""
        return inertia_diagonal(self.mass, self.yaw_inertia, self.added_mass)

    def steady_surge_speed(self, total_thrust: float) -> float:
        """Steady surge speed (m/s) under a constant total forward thrust (N), no current."""
        return steady_rate(self.linear_damping[0], self.quadratic_damping[0], total_thrust)

    @property
    def top_speed(self) -> float:
        """Steady surge speed with both thrusters at full forward thrust (m/s)."""
        return self.steady_surge_speed(2.0 * self.max_thrust_forward)


def inertia_diagonal(
    mass: float, yaw_inertia: float, added_mass: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Diagonal (kg, kg, kg m^2) of M_RB + M_A for a CG at the body origin."""
    return (mass + added_mass[0], mass + added_mass[1], yaw_inertia + added_mass[2])


def steady_rate(linear: float, quadratic: float, force: float) -> float:
    """Steady speed (m/s or rad/s) where ``linear x + quadratic x^2`` balances ``force`` > 0.

    Infinite when the axis has no damping at all.
    """
    if quadratic == 0.0:
        return force / linear if linear > 0 else math.inf
    return (-linear + math.sqrt(linear * linear + 4.0 * quadratic * force)) / (2.0 * quadratic)


def replace(params: VesselParams, **changes: Any) -> VesselParams:
    """Module-level alias of `VesselParams.replace` for keyword (non-dotted) changes."""
    return params.replace(changes)


def _split_path(path: str) -> tuple[str, str | None]:
    parts = path.split(".")
    valid = VesselParams.paths()
    if len(parts) == 1 and parts[0] in _TRIPLES + _SCALARS:
        return parts[0], None
    if len(parts) == 2 and parts[0] in _TRIPLES and parts[1] in AXES:
        return parts[0], parts[1]
    raise ValueError(f"unknown vessel parameter path {path!r}; valid paths: {list(valid)}")


def _check_magnitude(name: str, x: float, *, may_be_zero: bool) -> None:
    if not math.isfinite(x):
        raise ValueError(f"VesselParams.{name} must be finite, got {x!r}")
    if x < 0 or (x == 0 and not may_be_zero):
        bound = ">= 0" if may_be_zero else "> 0"
        raise ValueError(f"VesselParams.{name} must be {bound} (a positive magnitude), got {x!r}")


def otter() -> VesselParams:
    """The Maritime Robotics Otter USV (Fossen 2021; python vehicle simulator ``otter.py``).

    Reduced to 3-DOF (surge, sway, yaw) with the centre of gravity at the body origin:

    - mass: 55 kg hull + 25 kg payload = 80 kg; length L = 2.0 m.
    - yaw inertia: hull radius of gyration R66 = 0.25 L about the hull's CG, plus the parallel
      axis terms of hull (CG at x = 0.2 m) and payload (x = 0.05 m) about the combined CG:
      I_z = 55 (0.5)^2 + 55 (0.2 - x_g)^2 + 25 (0.05 - x_g)^2 = 14.14 kg m^2.
    - added mass, as in ``otter.py``, from the 55 kg hull (the payload entrains no water):
      X_udot = -0.1 m_hull = -5.5 kg, Y_vdot = -1.5 m_hull = -82.5 kg,
      N_rdot = -1.7 I_hull = -23.4 kg m^2 with I_hull = m_hull (0.25 L)^2.
    - linear damping: X_u from the bollard-pull relation 24.4 g N of thrust at U_max = 6 kn
      (3.0864 m/s): X_u = -24.4 g / U_max = -77.55 N s/m. Sway and yaw from time constants
      T_v = T_r = 1 s: Y_v = -(m - Y_vdot) / T_v, N_r = -(I_z - N_rdot) / T_r.
    - quadratic damping: yaw N_|r|r = 10 N_r (Fossen's nonlinear yaw damping in ``otter.py``);
      sway Y_|v|v = 1/2 rho C_d T L from cross-flow drag with C_d = 1.0 and the draft of the
      two pontoons (beam 0.25 m, block coefficient 0.4) displacing the full 80 kg,
      T = (m / rho) / (2 * 0.4 * 0.25 * L) = 0.195 m; surge X_|u|u = 1/2 rho S C_f, ITTC-57
      skin friction C_f = 0.00328 (Re = 6e6) over the pontoons' flat bottoms S = 1.0 m^2. The
      issue asks for quadratic damping on every axis; this small surge term lowers the top
      speed to 2.90 m/s, 6% below the 3.09 m/s that X_u alone gives.
    - thrusters: propeller lever arm 0.395 m; thrust per propeller at most 24.4 g / 2 forward
      and 13.6 g / 2 reverse; propeller time constant 0.1 s. Hull radius L / 2 = 1.0 m.
    """
    g, rho = GRAVITY_M_S2, WATER_DENSITY_KG_M3
    m_hull, m_payload, length = 55.0, 25.0, 2.0
    mass = m_hull + m_payload
    x_g = (m_hull * 0.2 + m_payload * 0.05) / mass
    yaw_inertia = (
        m_hull * (0.25 * length) ** 2 + m_hull * (0.2 - x_g) ** 2 + m_payload * (0.05 - x_g) ** 2
    )
    hull_yaw_inertia = m_hull * (0.25 * length) ** 2
    added = (0.1 * m_hull, 1.5 * m_hull, 1.7 * hull_yaw_inertia)
    u_max = 6.0 * 0.5144
    linear = (
        24.4 * g / u_max,
        (mass + added[1]) / 1.0,
        (yaw_inertia + added[2]) / 1.0,
    )
    pontoon_beam, block_coefficient = 0.25, 0.4
    draft = (mass / rho) / (2.0 * block_coefficient * pontoon_beam * length)
    drag_coefficient, friction_coefficient, bottom_area = 1.0, 0.00328, 1.0
    quadratic = (
        0.5 * rho * bottom_area * friction_coefficient,
        0.5 * rho * drag_coefficient * draft * length,
        10.0 * linear[2],
    )
    return VesselParams(
        mass=mass,
        yaw_inertia=yaw_inertia,
        added_mass=added,
        linear_damping=linear,
        quadratic_damping=quadratic,
        thruster_lever_arm=0.395,
        max_thrust_forward=24.4 * g / 2.0,
        max_thrust_reverse=13.6 * g / 2.0,
        thruster_time_constant=0.1,
        hull_radius=length / 2.0,
    )


PAPER_SCALE = 2.0
"""Froude scale factor lambda = L_otter / L_paper = 2.0 m / 1.0 m from the Otter to the paper's
vessel (hull radius 0.5 m)."""


def froude_scale(params: VesselParams, scale: float) -> VesselParams:
    """Froude-scale a vessel down by ``scale`` (lambda: full size / model size).

    Lengths scale with lambda, velocities and times with lambda^0.5, masses and forces with
    lambda^3, moments of inertia with lambda^5. Hence linear damping scales with lambda^2.5
    (surge, sway) and lambda^4.5 (yaw), quadratic damping with lambda^2 and lambda^5.
    """
    lam = float(scale)
    if not (math.isfinite(lam) and lam > 0):
        raise ValueError(f"Froude scale factor must be a positive number, got {scale!r}")
    return VesselParams(
        mass=params.mass / lam**3,
        yaw_inertia=params.yaw_inertia / lam**5,
        added_mass=(
            params.added_mass[0] / lam**3,
            params.added_mass[1] / lam**3,
            params.added_mass[2] / lam**5,
        ),
        linear_damping=(
            params.linear_damping[0] / lam**2.5,
            params.linear_damping[1] / lam**2.5,
            params.linear_damping[2] / lam**4.5,
        ),
        quadratic_damping=(
            params.quadratic_damping[0] / lam**2,
            params.quadratic_damping[1] / lam**2,
            params.quadratic_damping[2] / lam**5,
        ),
        thruster_lever_arm=params.thruster_lever_arm / lam,
        max_thrust_forward=params.max_thrust_forward / lam**3,
        max_thrust_reverse=params.max_thrust_reverse / lam**3,
        thruster_time_constant=params.thruster_time_constant / lam**0.5,
        hull_radius=params.hull_radius / lam,
    )


def paper() -> VesselParams:
    """The paper's vessel: the Otter Froude-scaled by lambda = 2 to a 1 m hull (radius 0.5 m).

    Mass 10 kg, top speed 2.06 m/s, comfortably above the 1 m/s cruise speed of the scenes.
    """
    return froude_scale(otter(), PAPER_SCALE)


_PRESETS = {"otter": otter, "paper": paper}
