"""Vessel coefficients of a 3-DOF maneuvering model (Fossen 2021, Ch. 6), in SI units.

`VesselParams` is the single source of truth for every rigid-body, hydrodynamic and thruster
coefficient; sweeps address its fields by dotted path (``"linear_damping.sway"``). Hydrodynamic
derivatives are positive magnitudes: ``added_mass[0] = -X_udot``, ``linear_damping[0] = -X_u``.

The model, written at the body origin (CO: the hull's midship point on the centre line, the
point MuJoCo's joints and ``Trajectory.x, y`` describe), in the package's frames (body x
forward, y to port, r counter-clockwise):

    M_RB nu_dot + M_A nu_r_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r = tau

    M_RB = [[m, 0, 0], [0, m, m x_g], [0, m x_g, I_CO]],   I_CO = I_CG + m x_g^2
    M_A  = [[a_u, 0, 0], [0, a_v, a_vr], [0, a_vr, a_r]]
    D(nu_r) nu_r = (d_u + q_u|u_r|) u_r, (d_v + q_v|v_r|) v_r, (d_r + q_r|r|) r  minus the
                   cross-flow drag (Y_cf, N_cf) of `usv_mujoco.vessel.hydrodynamics`

with x_g the centre of gravity's distance forward of the CO, nu_r = nu - nu_c the velocity
through the water and C_RB, C_A the skew-symmetric Coriolis-centripetal matrices of the
momenta M_RB nu and M_A nu_r.
"""

from __future__ import annotations

import bisect
import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

from usv_mujoco.vessel.exposure import (
    OTTER_LENGTH_M,
    Pontoons,
    Windage,
    check_finite,
    otter_pontoons,
    otter_windage,
)

GRAVITY_M_S2 = 9.81
"""Standard gravity (m/s^2), as used by Fossen's Otter model."""

WATER_DENSITY_KG_M3 = 1025.0
"""Sea-water density (kg/m^3) of Fossen's ``otter.py`` (displacement and draft)."""

AXES = ("surge", "sway", "yaw")
"""Names of the three components of every per-axis coefficient, in order."""

_TRIPLES = ("added_mass", "linear_damping", "quadratic_damping")
_POSITIVE = ("mass", "yaw_inertia", "thruster_lever_arm", "max_thrust_forward",
             "thruster_time_constant", "hull_radius", "hull_length", "draft", "water_density")
_NON_NEGATIVE = ("max_thrust_reverse", "crossflow_drag_coefficient")
_SIGNED = ("cg_x", "added_mass_sway_yaw")
_SCALARS = _POSITIVE + _NON_NEGATIVE + _SIGNED
"""Every float field: the scalar paths a sweep may vary."""
EXPOSURE = ("windage", "pontoons")
"""The fields only wind and waves act on."""


@dataclasses.dataclass(frozen=True)
class VesselParams:
    """Rigid-body, hydrodynamic and thruster coefficients of one vessel (SI units)."""

    mass: float
    """Rigid-body mass m (kg)."""
    yaw_inertia: float
    """Rigid-body yaw moment of inertia I_CG about the vertical axis through the CG (kg m^2)."""
    added_mass: tuple[float, float, float]
    """Added mass at the body origin (-X_udot kg, -Y_vdot kg, -N_rdot kg m^2)."""
    linear_damping: tuple[float, float, float]
    """Linear damping (-X_u N s/m, -Y_v N s/m, -N_r N m s/rad)."""
    quadratic_damping: tuple[float, float, float]
    """Quadratic damping on top of the cross-flow drag (-X_|u|u N s^2/m^2, -Y_|v|v N s^2/m^2,
    -N_|r|r N m s^2/rad^2)."""
    thruster_lever_arm: float
    """Lateral distance of each of the two stern thrusters from the centre line (m)."""
    max_thrust_forward: float
    """Largest forward thrust of one thruster (N)."""
    max_thrust_reverse: float
    """Largest reverse thrust of one thruster, as a positive magnitude (N)."""
    thruster_time_constant: float
    """Time constant of each thruster's first-order lag (s), on the propeller speed when
    `propeller_coefficients` is set, else on the thrust."""
    hull_radius: float
    """Collision radius of the hull (m)."""
    hull_length: float
    """Length L over which the cross-flow strips are integrated, centred on the origin (m)."""
    draft: float
    """Draft T of the cross-flow strips (m)."""
    cg_x: float = 0.0
    """Distance x_g of the centre of gravity forward of the body origin (m); y_g = 0."""
    added_mass_sway_yaw: float = 0.0
    """Sway-yaw added mass -Y_rdot = -N_vdot at the body origin (kg m); may be negative."""
    crossflow_drag_coefficient: float = 0.0
    """2-D cross-flow drag coefficient C_D of the hull sections (-); 0: no cross-flow drag."""
    crossflow_strips: int = 20
    """Strip intervals n: points x_i = -L/2 + i L/n, i = 0..n, each weighted L/n (as Fossen's
    ``gnc.crossFlowDrag``)."""
    water_density: float = WATER_DENSITY_KG_M3
    """Density of the water the cross-flow drag acts in (kg/m^3)."""
    propeller_coefficients: tuple[float, float] | None = None
    """(k_forward, k_reverse) in N s^2/rad^2: each thruster's propeller speed n lags its command
    and its thrust is k_forward n|n| (n > 0) or k_reverse n|n| (n <= 0), as in Fossen's Otter;
    None: the thrust itself lags."""
    windage: Windage | None = None
    """What the wind acts on (`usv_mujoco.vessel.exposure.Windage`); None: the wind does not
    act on this vessel."""
    pontoons: Pontoons | None = None
    """The twin hull's pontoons the wave loads integrate over; None: the waves do not act on
    this vessel."""

    def __post_init__(self) -> None:
        for name in _TRIPLES:
            object.__setattr__(self, name, _triple(name, getattr(self, name)))
        for name in _SCALARS:
            x = _number(name, getattr(self, name))
            if name in _POSITIVE and x <= 0 or name in _NON_NEGATIVE and x < 0:
                bound = "> 0" if name in _POSITIVE else ">= 0"
                raise ValueError(f"VesselParams.{name} must be {bound}, got {x!r}")
            object.__setattr__(self, name, x)
        strips = self.crossflow_strips
        if isinstance(strips, bool) or not isinstance(strips, int) or strips < 1:
            raise ValueError(f"VesselParams.crossflow_strips must be an integer >= 1, got "
                             f"{strips!r}")
        if abs(self.cg_x) >= 0.5 * self.hull_length:
            raise ValueError(f"VesselParams.cg_x = {self.cg_x} m puts the CG outside the hull: "
                             f"|cg_x| must be < hull_length / 2 = {0.5 * self.hull_length} m")
        if self.propeller_coefficients is not None:
            pair = tuple(_number("propeller_coefficients", k)
                         for k in self.propeller_coefficients)
            if len(pair) != 2 or min(pair) <= 0:
                raise ValueError(f"VesselParams.propeller_coefficients must be None or two "
                                 f"numbers > 0 (k_forward, k_reverse), got "
                                 f"{self.propeller_coefficients!r}")
            object.__setattr__(self, "propeller_coefficients", pair)
        for name, kind in (("windage", Windage), ("pontoons", Pontoons)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise ValueError(f"VesselParams.{name} must be None or a {kind.__name__}, got "
                                 f"{value!r}")
        (_, _, _), (_, m22, m23), (_, _, m33) = self.mass_matrix
        if m22 * m33 <= m23 * m23:
            raise ValueError(f"VesselParams: the mass matrix M_RB + M_A is not positive "
                             f"definite (sway-yaw block {m22}, {m23}, {m33}); check "
                             f"added_mass_sway_yaw = {self.added_mass_sway_yaw}")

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

    def identity(self) -> dict[str, Any]:
        """What names this vessel in a saved policy's manifest: the preset it equals (None if
        it equals none) and the SHA-256 of its parameters but `EXPOSURE` (what only wind and
        waves act on, which a policy's task settings name; so the digest of a calm-water
        vessel is the same with or without them)."""
        fields = dataclasses.asdict(self)
        for name in EXPOSURE:
            del fields[name]
        text = json.dumps(fields, sort_keys=True, allow_nan=False)
        preset = next((name for name in sorted(_PRESETS) if _PRESETS[name]() == self), None)
        return {"preset": preset, "sha256": hashlib.sha256(text.encode()).hexdigest()}

    @staticmethod
    def paths() -> tuple[str, ...]:
        """Every numeric dotted path accepted by `replace` and `get` (what sweeps vary)."""
        out: list[str] = []
        for field in dataclasses.fields(VesselParams):
            if field.name in _TRIPLES:
                out.extend(f"{field.name}.{axis}" for axis in AXES)
                out.append(field.name)
            elif field.name in _SCALARS:
                out.append(field.name)
        return tuple(out)

    def get(self, path: str) -> Any:
        """The value at a dotted path such as ``"linear_damping.sway"`` or ``"mass"``."""
        field, axis = _split_path(path)
        value = getattr(self, field)
        return value if axis is None else value[AXES.index(axis)]

    def replace(self, changes: Mapping[str, Any] | None = None, **kwargs: Any) -> VesselParams:
        """A copy with fields changed; keys may be dotted paths (``"added_mass.sway"``) or any
        field name."""
        merged = dict(changes or {})
        merged.update(kwargs)
        updates: dict[str, Any] = {}
        names = {f.name for f in dataclasses.fields(VesselParams)}
        for path, value in merged.items():
            if path in names:
                updates[path] = value
                continue
            field, axis = _split_path(path)
            current = list(updates.get(field, getattr(self, field)))
            current[AXES.index(axis)] = value
            updates[field] = tuple(current)
        return dataclasses.replace(self, **updates)

    # -- derived quantities -------------------------------------------------------------------
    @property
    def yaw_inertia_origin(self) -> float:
        """Rigid-body yaw inertia about the body origin, I_CO = I_CG + m x_g^2 (kg m^2)."""
        return self.yaw_inertia + self.mass * self.cg_x**2

    @property
    def mass_matrix(self) -> tuple[tuple[float, float, float], ...]:
        """M = M_RB + M_A at the body origin (rows surge, sway, yaw; kg, kg m, kg m^2)."""
        a_u, a_v, a_r = self.added_mass
        m23 = self.mass * self.cg_x + self.added_mass_sway_yaw
        return ((self.mass + a_u, 0.0, 0.0), (0.0, self.mass + a_v, m23),
                (0.0, m23, self.yaw_inertia_origin + a_r))

    @property
    def crossflow_points(self) -> tuple[float, ...]:
        """Strip positions x_i along the hull (m), from the stern."""
        n, length = self.crossflow_strips, self.hull_length
        return tuple(-0.5 * length + i * length / n for i in range(n + 1))

    @property
    def crossflow_gain(self) -> float:
        """c h = 1/2 rho T C_D L / n, the cross-flow force per point per (m/s)^2 (N s^2/m^2)."""
        return (0.5 * self.water_density * self.draft * self.crossflow_drag_coefficient
                * self.hull_length / self.crossflow_strips)

    @property
    def yaw_quadratic_damping(self) -> float:
        """Quadratic yaw damping of a pure turn, N_|r|r plus the cross-flow strips' (N m s^2)."""
        strips = sum(abs(x) ** 3 for x in self.crossflow_points)
        return self.quadratic_damping[2] + self.crossflow_gain * strips

    def steady_surge_speed(self, total_thrust: float) -> float:
        """Steady surge speed (m/s) under a constant total forward thrust (N), no current."""
        return steady_rate(self.linear_damping[0], self.quadratic_damping[0], total_thrust)

    def steady_yaw_rate(self, moment: float) -> float:
        """Steady yaw rate (rad/s) of a pure turn under a constant yaw moment (N m) > 0."""
        return steady_rate(self.linear_damping[2], self.yaw_quadratic_damping, moment)

    @property
    def top_speed(self) -> float:
        """Steady surge speed with both thrusters at full forward thrust (m/s)."""
        return self.steady_surge_speed(2.0 * self.max_thrust_forward)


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
    if len(parts) == 1 and parts[0] in _TRIPLES + _SCALARS:
        return parts[0], None
    if len(parts) == 2 and parts[0] in _TRIPLES and parts[1] in AXES:
        return parts[0], parts[1]
    raise ValueError(
        f"unknown vessel parameter path {path!r}; valid paths: {list(VesselParams.paths())}"
    )


def _number(name: str, value: Any) -> float:
    """`check_finite` of field ``name``."""
    return check_finite(f"VesselParams.{name}", value)


def _triple(name: str, value: Any) -> tuple[float, float, float]:
    try:
        items = tuple(value)
    except TypeError as err:
        raise ValueError(f"VesselParams.{name} must be a sequence of 3 numbers (surge, sway, "
                         f"yaw), got {value!r}") from err
    if len(items) != 3:
        raise ValueError(f"VesselParams.{name} must have 3 entries (surge, sway, yaw), got "
                         f"{len(items)}: {value!r}")
    triple = tuple(_number(f"{name}.{axis}", x) for axis, x in zip(AXES, items, strict=True))
    for axis, x in zip(AXES, triple, strict=True):
        if x < 0:
            raise ValueError(f"VesselParams.{name}.{axis} must be >= 0 (a positive magnitude), "
                             f"got {x!r}")
    return triple


# -- presets ------------------------------------------------------------------------------------
HOERNER_BEAM_OVER_TWICE_DRAFT = (
    0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336, 0.9880,
    1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031,
)
"""B / 2T of Hoerner's 2-D cross-flow drag curve of a rectangular section (Hoerner, Fluid-Dynamic
Drag, 1965), at the points Fossen's ``gnc.Hoerner`` tabulates."""
HOERNER_DRAG_COEFFICIENT = (
    1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796, 0.8284,
    0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593,
)
"""C_D of Hoerner's curve at `HOERNER_BEAM_OVER_TWICE_DRAFT`."""


def hoerner_drag_coefficient(beam: float, draft: float) -> float:
    """2-D cross-flow drag coefficient C_D(B / 2T), linearly interpolated in Hoerner's curve
    (held constant beyond its ends), as Fossen's ``gnc.Hoerner`` computes it."""
    ratio, xs, ys = beam / (2.0 * draft), HOERNER_BEAM_OVER_TWICE_DRAFT, HOERNER_DRAG_COEFFICIENT
    if ratio <= xs[0]:
        return ys[0]
    if ratio >= xs[-1]:
        return ys[-1]
    k = bisect.bisect_right(xs, ratio)
    return ys[k - 1] + (ys[k] - ys[k - 1]) * (ratio - xs[k - 1]) / (xs[k] - xs[k - 1])


def otter() -> VesselParams:
    """The Maritime Robotics Otter USV of Fossen's PythonVehicleSimulator (``otter.py`` and
    ``gnc.py`` at commit c717e07), reduced to 3-DOF at its body origin (CO, midship).

    The reduction keeps rows and columns (surge, sway, yaw) of PVS's 6-DOF matrices and drops
    heave, roll and pitch (truncation, exact in steady state: PVS's restoring forces have no
    horizontal rows). Every number, from ``otter.py`` unless named:

    - mass: 55 kg hull + 25 kg payload = 80 kg; L = 2.0 m.
    - CG: x_g = (55 * 0.2 + 25 * 0.05) / 80 = 0.153125 m forward of the CO (PVS's r_g).
    - yaw inertia about the CG: ``Ig[2,2]`` as coded, 55 (0.25 L)^2 + 55 x_g^2 + 25 (0.05)^2
      = 15.1021 kg m^2, so I_CO = I_CG + m x_g^2 = 16.9779 kg m^2 = PVS's ``MRB[5,5]``.
    - added mass (PVS's ``MA`` is diagonal at the CO): X_udot = -0.1 * 55 = -5.5 kg,
      Y_vdot = -1.5 * 55 = -82.5 kg, N_rdot = -1.7 Ig[2,2] = -25.6736 kg m^2; no sway-yaw
      added mass. The sway-yaw coupling M[1,2] = m x_g = 12.25 kg m is the rigid body's.
    - linear damping: X_u = -24.4 g / U_max with U_max = 6 kn = 3.0864 m/s: -77.5544 N s/m;
      Y_v = -M[1,1] / T_sway and N_r = -M[2,2] / T_yaw with T_sway = T_yaw = 1 s:
      -162.5 N s/m and -42.6515 N m s.
    - quadratic damping: N_|r|r = 10 N_r = -426.5145 N m s^2 (``otter.py``'s nonlinear yaw
      damping); none in surge (PVS has none) and none in sway beyond the cross-flow drag.
    - cross-flow drag (``gnc.crossFlowDrag``): draft T = (80 / 1025) / (2 * 0.4 * 0.25 * 2)
      = 0.19512 m (two pontoons of beam 0.25 m, block coefficient 0.4, displacing 80 kg);
      C_D = Hoerner(B_pontoon / 2T = 0.6406) = 1.00418; water density 1026 kg/m^3
      (``gnc.crossFlowDrag``'s own); 20 intervals, 21 points.
    - windage and pontoons: `usv_mujoco.vessel.exposure`'s ``otter_windage``, ``otter_pontoons``.
    - thrusters: lever arm 0.395 m (``y_pont``); propeller-speed lag T_n = 0.1 s; thrust
      k_pos n|n| with k_pos = 0.02216 / 2, k_neg = 0.01289 / 2 N s^2/rad^2; limits 24.4 g / 2
      = 119.682 N forward and 13.6 g / 2 = 66.708 N reverse per propeller. Hull radius L / 2.

    Against PVS's manoeuvres (without the payload-force artefact of ``otter.py``, see
    ``tests/data/README.md``) the steady speeds, yaw rates and turning diameters agree within
    0.1%; ``tests/test_pvs_reference.py`` checks them.
    """
    g = GRAVITY_M_S2
    length, pontoon_beam = _OTTER_LENGTH_M, 0.25
    mass, x_g, i_cg, added = _otter_rigid_body_and_added_mass()
    linear = (24.4 * g / (6.0 * 0.5144), (mass + added[1]) / _OTTER_TIME_CONSTANT_S,
              (i_cg + mass * x_g**2 + added[2]) / _OTTER_TIME_CONSTANT_S)
    draft = (mass / WATER_DENSITY_KG_M3) / (2.0 * 0.4 * pontoon_beam * length)
    return VesselParams(
        mass=mass,
        yaw_inertia=i_cg,
        added_mass=added,
        linear_damping=linear,
        quadratic_damping=(0.0, 0.0, 10.0 * linear[2]),
        thruster_lever_arm=0.395,
        max_thrust_forward=24.4 * g / 2.0,
        max_thrust_reverse=13.6 * g / 2.0,
        thruster_time_constant=0.1,
        hull_radius=length / 2.0,
        hull_length=length,
        draft=draft,
        cg_x=x_g,
        crossflow_drag_coefficient=hoerner_drag_coefficient(pontoon_beam, draft),
        crossflow_strips=20,
        water_density=1026.0,
        propeller_coefficients=(0.02216 / 2.0, 0.01289 / 2.0),
        windage=otter_windage(),
        pontoons=otter_pontoons(),
    )


_OTTER_LENGTH_M = OTTER_LENGTH_M
_OTTER_TIME_CONSTANT_S = 1.0
"""PVS's sway and yaw time constants, which set its linear damping."""


def _otter_rigid_body_and_added_mass() -> tuple[float, float, float, tuple[float, ...]]:
    """The Otter's mass (kg), CG abscissa (m), yaw inertia about the CG (kg m^2) and added
    masses (X_udot, Y_vdot, N_rdot magnitudes), as `otter` derives them."""
    m_hull, m_payload = 55.0, 25.0
    mass = m_hull + m_payload
    x_g = (m_hull * 0.2 + m_payload * 0.05) / mass
    i_cg = m_hull * (0.25 * _OTTER_LENGTH_M) ** 2 + m_hull * x_g**2 + m_payload * 0.05**2
    return mass, x_g, i_cg, (0.1 * m_hull, 1.5 * m_hull, 1.7 * i_cg)


PAPER_SCALE = 2.0
"""Froude scale factor lambda = L_otter / L_paper = 2.0 m / 1.0 m from the Otter to the paper's
vessel (hull radius 0.5 m)."""


def froude_scale(params: VesselParams, scale: float) -> VesselParams:
    """Froude-scale a vessel down by ``scale`` (lambda: full size / model size).

    Lengths scale with lambda, velocities and times with lambda^0.5, masses and forces with
    lambda^3, moments of inertia with lambda^5. Hence linear damping scales with lambda^2.5
    (surge, sway) and lambda^4.5 (yaw), quadratic damping with lambda^2 and lambda^5, the
    sway-yaw added mass with lambda^4 and the propeller coefficients (T = k n^2, n ~
    lambda^-0.5) with lambda^4; C_D, the strips and the density do not change. The windage's
    areas scale with lambda^2, its lengths and the pontoons' with lambda.
    """
    lam = float(scale)
    if not (math.isfinite(lam) and lam > 0):
        raise ValueError(f"Froude scale factor must be a positive number, got {scale!r}")
    per_axis = {"added_mass": (3, 3, 5), "linear_damping": (2.5, 2.5, 4.5),
                "quadratic_damping": (2, 2, 5)}
    powers = {"mass": 3, "yaw_inertia": 5, "thruster_lever_arm": 1, "max_thrust_forward": 3,
              "max_thrust_reverse": 3, "thruster_time_constant": 0.5, "hull_radius": 1,
              "hull_length": 1, "draft": 1, "cg_x": 1, "added_mass_sway_yaw": 4}
    changes: dict[str, Any] = {
        name: tuple(x / lam**p for x, p in zip(getattr(params, name), exps, strict=True))
        for name, exps in per_axis.items()
    }
    changes.update({name: getattr(params, name) / lam**p for name, p in powers.items()})
    if params.propeller_coefficients is not None:
        changes["propeller_coefficients"] = tuple(k / lam**4 for k in
                                                  params.propeller_coefficients)
    for name in EXPOSURE:
        if getattr(params, name) is not None:
            changes[name] = getattr(params, name).froude_scaled(lam)
    return dataclasses.replace(params, **changes)


def paper() -> VesselParams:
    """The paper's vessel: the Otter Froude-scaled by lambda = 2 to a 1 m hull (radius 0.5 m).

    Mass 10 kg, top speed 2.18 m/s, comfortably above the 1 m/s cruise speed of the scenes.
    """
    return froude_scale(otter(), PAPER_SCALE)


_PRESETS = {"otter": otter, "paper": paper}
