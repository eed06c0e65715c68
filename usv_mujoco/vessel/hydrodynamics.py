"""Fossen's 3-DOF maneuvering model and its energy-consistent time step.

The body-frame equations of motion (Fossen 2021, centre of gravity at the body origin) are

    M_RB nu_dot + M_A nu_r_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r = tau

with nu = (u, v, r) the velocity over ground, nu_r = nu - nu_c the velocity through the water,
nu_c = R(psi)^T V_c the world-fixed current seen in the body frame (so that
nu_c_dot = r (v_c, -u_c, 0)), diagonal M_RB = diag(m, m, I_z), diagonal added mass
M_A = diag(a_u, a_v, a_r), skew-symmetric Coriolis-centripetal matrices

    C_RB(nu)  = [[0, 0, -m v], [0, 0, m u], [m v, -m u, 0]]
    C_A(nu_r) = [[0, 0, -a_v v_r], [0, 0, a_u u_r], [a_v v_r, -a_u u_r, 0]]

(the last row of C_A nu_r is the Munk moment (a_v - a_u) u_r v_r), and damping
D(nu_r) = diag(d_u + q_u |u_r|, d_v + q_v |v_r|, d_r + q_r |r|).

Time step. Moving nu_c terms to the right gives M nu_dot + K(nu, nu_r) nu = f with
M = M_RB + M_A and K = C_RB + C_A + D. `step_body_velocity` freezes K and f at a midpoint
estimate and applies the midpoint (Crank-Nicolson) rule to the linear part:

    M (nu' - nu) / dt + K* (nu' + nu) / 2 = f*

Because C_RB + C_A is skew-symmetric for any argument, this conserves the kinetic energy
1/2 nu^T M nu exactly when D = 0 and tau = 0, and makes it decrease monotonically when D > 0,
whatever the time step. A predictor pass (K at nu) followed by a corrector pass (K at the mean of
nu and the predicted nu') makes the step second-order accurate. The 3x3 system is an arrowhead
matrix and is solved in closed form with plain floats: this runs at every physics substep.
"""

from __future__ import annotations

import dataclasses
import functools
import math

from usv_mujoco.vessel.params import VesselParams, inertia_diagonal


@dataclasses.dataclass(frozen=True)
class HydroCoefficients:
    """Plain-float coefficients of the 3-DOF model, ready for the per-substep update."""

    mass: float
    """Rigid-body mass m (kg)."""
    yaw_inertia: float
    """Rigid-body yaw inertia I_z (kg m^2)."""
    added_surge: float
    """Added mass a_u = -X_udot (kg)."""
    added_sway: float
    """Added mass a_v = -Y_vdot (kg)."""
    added_yaw: float
    """Added inertia a_r = -N_rdot (kg m^2)."""
    linear: tuple[float, float, float]
    """Linear damping (N s/m, N s/m, N m s/rad)."""
    quadratic: tuple[float, float, float]
    """Quadratic damping (N s^2/m^2, N s^2/m^2, N m s^2/rad^2)."""

    @classmethod
    def from_params(
        cls, params: VesselParams, mass: float | None = None, yaw_inertia: float | None = None
    ) -> HydroCoefficients:
        """Coefficients from `params`; rigid-body terms may come from a compiled MJCF model."""
        return cls(
            mass=params.mass if mass is None else float(mass),
            yaw_inertia=params.yaw_inertia if yaw_inertia is None else float(yaw_inertia),
            added_surge=params.added_mass[0],
            added_sway=params.added_mass[1],
            added_yaw=params.added_mass[2],
            linear=params.linear_damping,
            quadratic=params.quadratic_damping,
        )

    @functools.cached_property
    def packed(self) -> tuple[float, ...]:
        """(m, a_u, a_v, m_11, m_22, m_33, d_u, d_v, d_r, q_u, q_v, q_r) for the hot loop."""
        return (self.mass, self.added_surge, self.added_sway, *self.total_inertia,
                *self.linear, *self.quadratic)

    @property
    def total_inertia(self) -> tuple[float, float, float]:
        """Diagonal of M = M_RB + M_A."""
        return inertia_diagonal(
            self.mass, self.yaw_inertia, (self.added_surge, self.added_sway, self.added_yaw)
        )


def kinetic_energy(coeffs: HydroCoefficients, u: float, v: float, r: float) -> float:
    """Kinetic energy 1/2 nu^T (M_RB + M_A) nu of vessel and entrained water (J)."""
    m1, m2, m3 = coeffs.total_inertia
    return 0.5 * (m1 * u * u + m2 * v * v + m3 * r * r)


def step_body_velocity(
    coeffs: HydroCoefficients,
    u: float,
    v: float,
    r: float,
    psi: float,
    tau: tuple[float, float, float],
    current: tuple[float, float],
    dt: float,
) -> tuple[float, float, float]:
    """Body velocity over ground (u, v, r) after one step of `dt` seconds.

    ``psi`` is the heading (rad) at the start of the step, ``tau`` the body-frame force and
    moment from the thrusters (N, N, N m), ``current`` the world-frame current (m/s).
    """
    m, a_u, a_v, m1, m2, m3, d_u, d_v, d_r, q_u, q_v, q_r = coeffs.packed
    vcx, vcy = current
    has_current = vcx != 0.0 or vcy != 0.0
    m1_dt, m2_dt, m3_dt = m1 / dt, m2 / dt, m3 / dt
    tau_u, tau_v, tau_r = tau
    uc = vc = 0.0
    us, vs, rs = u, v, r  # midpoint estimate: the start state for the predictor pass
    for _ in range(2):
        if has_current:
            heading = psi + 0.5 * dt * rs
            c, s = math.cos(heading), math.sin(heading)
            uc, vc = c * vcx + s * vcy, -s * vcx + c * vcy
        ur, vr = us - uc, vs - vc
        half_d1 = 0.5 * (d_u + q_u * abs(ur))
        half_d2 = 0.5 * (d_v + q_v * abs(vr))
        half_d3 = 0.5 * (d_r + q_r * abs(rs))
        # Half the skew Coriolis entries: K[0, 2] = -K[2, 0] = 2 h13, K[1, 2] = -K[2, 1] = 2 h23.
        h13 = -0.5 * (m * vs + a_v * vr)
        h23 = 0.5 * (m * us + a_u * ur)
        b1 = (m1_dt - half_d1) * u - h13 * r + tau_u
        b2 = (m2_dt - half_d2) * v - h23 * r + tau_v
        b3 = h13 * u + h23 * v + (m3_dt - half_d3) * r + tau_r
        if has_current:
            b1 += a_u * rs * vc + 2.0 * half_d1 * uc
            b2 += -a_v * rs * uc + 2.0 * half_d2 * vc
            b3 += a_v * vr * uc - a_u * ur * vc
        a1 = m1_dt + half_d1
        a2 = m2_dt + half_d2
        g13, g23 = h13 / a1, h23 / a2
        r_new = (b3 + g13 * b1 + g23 * b2) / (m3_dt + half_d3 + g13 * h13 + g23 * h23)
        u_new = (b1 - h13 * r_new) / a1
        v_new = (b2 - h23 * r_new) / a2
        us, vs, rs = 0.5 * (u + u_new), 0.5 * (v + v_new), 0.5 * (r + r_new)
    return u_new, v_new, r_new
