"""The 3-DOF maneuvering equations (`usv_mujoco.vessel.params`) and their energy-consistent step.

With the current moved to the right-hand side the velocity equation reads

    M nu_dot + K(nu, nu_r) nu = f,      K = C_RB(nu) + C_A(nu_r) + D(nu_r),
    f = tau + M_A nu_c_dot + (C_A(nu_r) + D(nu_r)) nu_c,   nu_c_dot = r (v_c, -u_c, 0),

with nu = (u, v, r) over ground at the body origin, nu_c = R(psi)^T V_c the world-fixed current
seen in the body frame and nu_r = nu - nu_c. M = M_RB + M_A is symmetric positive definite,

    M_RB = [[m, 0, 0], [0, m, m x_g], [0, m x_g, I_z]],   M_A = [[a_u, 0, 0], [0, a_v, a_vr],
                                                                 [0, a_vr, a_r]]

(I_z about the body origin; a_* = -X_udot, -Y_vdot, -Y_rdot = -N_vdot, -N_rdot). The
Coriolis-centripetal matrices are those of the momenta, C(p) = [[0, 0, -p_y], [0, 0, p_x],
[p_y, -p_x, 0]] with p = M_RB nu for C_RB and p = M_A nu_r for C_A (whose yaw row is the Munk
moment): skew-symmetric for any argument.

Damping D = diag(d_u + q_u |u_r|, d_v + q_v |v_r|, d_r + q_r |r|) + D_cf, where D_cf is
Fossen's strip-theory cross-flow drag (``gnc.crossFlowDrag``) written as a damping matrix:
over the points x_i = -L/2 + i L/n (i = 0..n), w_i = v_r + x_i r,

    Y_cf = -c sum_i w_i |w_i|,   N_cf = -c sum_i x_i w_i |w_i|,   c = 1/2 rho T C_D L / n,
    D_cf = c sum_i |w_i| [[1, x_i], [x_i, x_i^2]]    (on (v_r, r): D_cf (v_r, r) = -(Y, N)),

symmetric positive semi-definite, so D >= 0.

Time step (`midpoint_step`): K and f are frozen at a midpoint estimate nu* and the linear part
is stepped by the midpoint (Crank-Nicolson) rule,

    (M / dt + K* / 2) nu' = (M / dt - K* / 2) nu + f*.

Multiplying by (nu' + nu)^T / 2 gives E' - E = dt [-nubar^T D* nubar + nubar^T f*] exactly for
E = 1/2 nu^T M nu (M symmetric, the C part of K* skew), whatever nu* is: the undamped kinetic
energy is conserved to round-off for any dt, and with damping it can only decrease. The estimate
must be second-order accurate for the step to be second order: the MuJoCo coupling extrapolates
it from the previous substep's velocity; `step_body_velocity` makes one with a predictor pass.
Surge meets sway and yaw only through the Coriolis column, so surge is eliminated and the
sway-yaw 2x2 is solved by Cramer's rule.

The kernels are compiled (numba) and written for one vessel; callers loop over vessels.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from usv_mujoco.vessel.params import VesselParams

HULL = np.dtype([
    ("m", "f8"), ("x_g", "f8"), ("I_z", "f8"),
    ("a_u", "f8"), ("a_v", "f8"), ("a_vr", "f8"), ("a_r", "f8"),
    ("d_u", "f8"), ("d_v", "f8"), ("d_r", "f8"),
    ("q_u", "f8"), ("q_v", "f8"), ("q_r", "f8"),
    ("strips", "i8"), ("strip_first", "f8"), ("strip_step", "f8"), ("crossflow_gain", "f8"),
])
"""One hull's coefficients for the kernels (SI units): rigid-body mass m (kg), CG forward of the
body origin x_g (m) and yaw inertia about the origin I_z (kg m^2); added masses a_u, a_v, a_vr,
a_r; linear damping d_* (N s/m, N m s); quadratic damping q_* (N s^2/m^2, N m s^2); the strips'
count n, first point -L/2 and spacing L/n (m) and gain c (N s^2/m^2)."""


@dataclasses.dataclass(frozen=True)
class HydroCoefficients:
    """A hull's coefficients: `HULL` as a record for the kernels, and its rigid-body terms."""

    record: np.ndarray
    """Shape (1,) of dtype `HULL`; ``record[0]`` is what the kernels take."""

    @classmethod
    def from_params(
        cls, params: VesselParams, mass: float | None = None, yaw_inertia: float | None = None,
        cg_x: float | None = None,
    ) -> HydroCoefficients:
        """Coefficients of ``params``; the rigid-body terms may come from a compiled model
        (``yaw_inertia`` about the CG)."""
        m = params.mass if mass is None else float(mass)
        x_g = params.cg_x if cg_x is None else float(cg_x)
        i_cg = params.yaw_inertia if yaw_inertia is None else float(yaw_inertia)
        record = np.zeros(1, HULL)
        hull = record[0]
        hull["m"], hull["x_g"], hull["I_z"] = m, x_g, i_cg + m * x_g * x_g
        hull["a_u"], hull["a_v"], hull["a_r"] = params.added_mass
        hull["a_vr"] = params.added_mass_sway_yaw
        hull["d_u"], hull["d_v"], hull["d_r"] = params.linear_damping
        hull["q_u"], hull["q_v"], hull["q_r"] = params.quadratic_damping
        hull["strips"] = params.crossflow_strips
        hull["strip_first"] = -0.5 * params.hull_length
        hull["strip_step"] = params.hull_length / params.crossflow_strips
        hull["crossflow_gain"] = params.crossflow_gain
        record.flags.writeable = False
        return cls(record)

    @property
    def hull(self) -> np.void:
        """The `HULL` record the kernels take."""
        return self.record[0]

    @property
    def mass(self) -> float:
        """Rigid-body mass m (kg)."""
        return float(self.hull["m"])

    @property
    def cg_x(self) -> float:
        """CG forward of the body origin x_g (m)."""
        return float(self.hull["x_g"])

    @property
    def yaw_inertia_origin(self) -> float:
        """Rigid-body yaw inertia about the body origin I_z (kg m^2)."""
        return float(self.hull["I_z"])


@njit(cache=True)
def crossflow_damping(hull, v_r: float, r: float) -> tuple[float, float, float]:
    """(D22, D23, D33) of the strip-theory cross-flow damping matrix at (v_r, r)."""
    d22 = d23 = d33 = 0.0
    for i in range(hull.strips + 1):
        x = hull.strip_first + i * hull.strip_step
        speed = abs(v_r + x * r)
        d22 += speed
        d23 += x * speed
        d33 += x * x * speed
    c = hull.crossflow_gain
    return c * d22, c * d23, c * d33


@njit(cache=True)
def kinetic_energy(hull, u: float, v: float, r: float) -> float:
    """Kinetic energy 1/2 nu^T (M_RB + M_A) nu of vessel and entrained water (J)."""
    m11 = hull.m + hull.a_u
    m22 = hull.m + hull.a_v
    m23 = hull.m * hull.x_g + hull.a_vr
    m33 = hull.I_z + hull.a_r
    return 0.5 * (m11 * u * u + m22 * v * v + 2.0 * m23 * v * r + m33 * r * r)


@njit(cache=True)
def midpoint_step(hull, nu: tuple[float, float, float], psi: float,
                  tau: tuple[float, float, float], current: tuple[float, float], dt: float,
                  nu_mid: tuple[float, float, float]) -> tuple[float, float, float]:
    """Body velocity over ground (u', v', r') after ``dt`` seconds from ``nu`` = (u, v, r) at
    heading ``psi`` under the body-frame force and moment ``tau`` (N, N, N m) and a
    world-frame ``current`` (east, north) in m/s, with K and f frozen at the midpoint estimate
    ``nu_mid``."""
    u, v, r = nu
    tau_u, tau_v, tau_r = tau
    current_east, current_north = current
    u_mid, v_mid, r_mid = nu_mid
    m, x_g = hull.m, hull.x_g
    m11 = m + hull.a_u
    m22 = m + hull.a_v
    m23 = m * x_g + hull.a_vr
    m33 = hull.I_z + hull.a_r
    # The current in the body frame in the middle of the step, and the velocity through water.
    u_c = v_c = 0.0
    if current_east != 0.0 or current_north != 0.0:
        heading = psi + 0.5 * dt * r_mid
        c, s = math.cos(heading), math.sin(heading)
        u_c = c * current_east + s * current_north
        v_c = c * current_north - s * current_east
    u_r, v_r = u_mid - u_c, v_mid - v_c
    # Momenta of hull and added mass: C_RB(nu) + C_A(nu_r) = C(p_x, p_y).
    pa_x = hull.a_u * u_r
    pa_y = hull.a_v * v_r + hull.a_vr * r_mid
    p_x = m * u_mid + pa_x
    p_y = m * v_mid + m * x_g * r_mid + pa_y
    # Damping D(nu_r).
    cf22, cf23, cf33 = crossflow_damping(hull, v_r, r_mid)
    d11 = hull.d_u + hull.q_u * abs(u_r)
    d22 = hull.d_v + hull.q_v * abs(v_r) + cf22
    d23 = cf23
    d33 = hull.d_r + hull.q_r * abs(r_mid) + cf33
    # K = C(p) + D (K12 = K21 = 0).
    k11, k13 = d11, -p_y
    k22, k23 = d22, p_x + d23
    k31, k32, k33 = p_y, d23 - p_x, d33
    # f = tau + M_A nu_c_dot + (C_A(nu_r) + D) nu_c.
    f_u = tau_u + hull.a_u * r_mid * v_c + d11 * u_c
    f_v = tau_v - hull.a_v * r_mid * u_c + d22 * v_c
    f_r = tau_r - hull.a_vr * r_mid * u_c + pa_y * u_c - pa_x * v_c + d23 * v_c
    # (M / dt + K / 2) nu' = (M / dt - K / 2) nu + f.
    a11, a13 = m11 / dt + 0.5 * k11, 0.5 * k13
    a22, a23 = m22 / dt + 0.5 * k22, m23 / dt + 0.5 * k23
    a31, a32, a33 = 0.5 * k31, m23 / dt + 0.5 * k32, m33 / dt + 0.5 * k33
    b1 = (m11 / dt - 0.5 * k11) * u - 0.5 * k13 * r + f_u
    b2 = (m22 / dt - 0.5 * k22) * v + (m23 / dt - 0.5 * k23) * r + f_v
    b3 = -0.5 * k31 * u + (m23 / dt - 0.5 * k32) * v + (m33 / dt - 0.5 * k33) * r + f_r
    # Row 1 gives u' = (b1 - a13 r') / a11; put it into row 3, then Cramer's rule on (v', r').
    g = a31 / a11
    a33 -= g * a13
    b3 -= g * b1
    det = a22 * a33 - a23 * a32
    v_next = (b2 * a33 - a23 * b3) / det
    r_next = (a22 * b3 - a32 * b2) / det
    return (b1 - a13 * r_next) / a11, v_next, r_next


def step_body_velocity(coeffs: HydroCoefficients, nu: tuple[float, float, float], psi: float,
                       tau: tuple[float, float, float], current: tuple[float, float] | None,
                       dt: float, midpoint: tuple[float, float, float] | None = None
                       ) -> tuple[float, float, float]:
    """Body velocity over ground (u', v', r') after one step of ``dt`` seconds from ``nu`` =
    (u, v, r).

    ``psi`` is the heading (rad) at the start of the step, ``tau`` the body-frame force and
    moment (N, N, N m) over the step, ``current`` the world-frame current (east, north) in m/s
    (None: still water), and ``midpoint`` a second-order estimate (u*, v*, r*) of the velocity
    in the middle of the step, or None to make one with a predictor pass.
    """
    hull, psi, dt = coeffs.hull, float(psi), float(dt)
    nu, tau = _floats(nu), _floats(tau)
    current = (0.0, 0.0) if current is None else _floats(current)
    if midpoint is None:
        predicted = midpoint_step(hull, nu, psi, tau, current, dt, nu)
        midpoint = tuple(0.5 * (a + b) for a, b in zip(nu, predicted, strict=True))
    return midpoint_step(hull, nu, psi, tau, current, dt, _floats(midpoint))


def _floats(values) -> tuple[float, ...]:
    """``values`` as a tuple of Python floats (one compiled signature for every caller)."""
    return tuple(float(x) for x in values)
