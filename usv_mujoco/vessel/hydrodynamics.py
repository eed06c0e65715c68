"""The 3-DOF maneuvering equations (`usv_mujoco.vessel.params`) and their energy-consistent step.

With the current moved to the right-hand side the velocity equation reads

    M nu_dot + K(nu, nu_r) nu = f,      K = C_RB(nu) + C_A(nu_r) + D(nu_r),
    f = tau + M_A nu_c_dot + (C_A(nu_r) + D(nu_r)) nu_c,   nu_c_dot = r (v_c, -u_c, 0),

with nu = (u, v, r) over ground at the body origin, nu_c = R(psi)^T V_c the world-fixed current
seen in the body frame and nu_r = nu - nu_c. M = M_RB + M_A is symmetric positive definite (its
sway-yaw entry m x_g + a_vr couples the two axes). The Coriolis-centripetal matrices are those
of the momenta, C(p) = [[0, 0, -p_y], [0, 0, p_x], [p_y, -p_x, 0]] with p = M_RB nu for C_RB
and p = M_A nu_r for C_A (whose yaw row is the Munk moment): skew-symmetric for any argument.

Cross-flow drag by strip theory, as Fossen's ``gnc.crossFlowDrag``: over the points
x_i = -L/2 + i h (i = 0..n, h = L / n, each weighted h),

    Y_cf = -c h sum_i w_i |w_i|,   N_cf = -c h sum_i x_i w_i |w_i|,   w_i = v_r + x_i r,
    c = 1/2 rho T C_D,

which couples sway and yaw. Written as a damping matrix on (v_r, r),
D_cf = c h sum_i |w_i| [[1, x_i], [x_i, x_i^2]] is symmetric positive semi-definite, and
D = diag(d_u + q_u|u_r|, d_v + q_v|v_r|, d_r + q_r|r|) + D_cf >= 0.

Time step (`step_body_velocity`): K and f are frozen at a midpoint estimate nu* and the linear
part is stepped by the midpoint (Crank-Nicolson) rule,

    M (nu' - nu) / dt + K* (nu' + nu) / 2 = f*.

The estimate needs to be second-order accurate for the step to be second order: the caller
passes one (the MuJoCo coupling extrapolates it from the previous substep's velocity,
nu* = nu + (nu - nu_previous) / 2, which costs nothing), or a predictor pass makes one
(nu* = (nu + nu'_predicted) / 2 with nu'_predicted the step frozen at nu). Multiplying by
(nu' + nu)^T / 2 gives E' - E = dt [-nubar^T D* nubar + nubar^T f*] exactly for
E = 1/2 nu^T M nu (M symmetric, the C part of K* skew) whatever nu* is: the undamped kinetic
energy is conserved to round-off for any dt, and with damping it can only decrease. The 3x3
system has zeros at [0, 1] and [1, 0] (surge meets sway and yaw only through the Coriolis
column): surge is eliminated and the sway-yaw 2x2 is solved by Cramer's rule, with plain
arithmetic, at every physics substep.

One implementation for one vessel and for a batch: the functions take the array namespace
``xp`` of `usv_mujoco.vessel.arrays` (plain floats, or numpy arrays of shape (N,)).
"""

from __future__ import annotations

import dataclasses
import math

from usv_mujoco.vessel.arrays import FLOATS
from usv_mujoco.vessel.params import VesselParams

_TINY = 1e-300
"""Keeps the cross-flow sign-change index finite at r = 0 (it is clipped right after)."""


@dataclasses.dataclass(frozen=True)
class HydroCoefficients:
    """Plain-float coefficients of the 3-DOF model, packed for the per-substep update."""

    mass: float
    """Rigid-body mass m (kg)."""
    cg_x: float
    """CG forward of the body origin x_g (m)."""
    yaw_inertia_origin: float
    """Rigid-body yaw inertia about the body origin I_CO (kg m^2)."""
    packed: tuple[float, ...]
    """The hot loop's numbers, in `midpoint_step`'s order (halves folded in)."""
    crossflow: tuple[float, ...]
    """The strips' numbers, in `crossflow_damping`'s order."""
    half_crossflow: tuple[float, ...]
    """The same for half the cross-flow damping (what the midpoint rule uses)."""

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
        i_co = i_cg + m * x_g * x_g
        a_u, a_v, a_r = params.added_mass
        a_vr = params.added_mass_sway_yaw
        n, length = params.crossflow_strips, params.hull_length
        h, a = length / n, -0.5 * length
        d_u, d_v, d_r = params.linear_damping
        q_u, q_v, q_r = params.quadratic_damping
        packed = (
            m, m * x_g, a_u, a_v, a_vr,
            m + a_u, m + a_v, m * x_g + a_vr, i_co + a_r,
            0.5 * d_u, 0.5 * d_v, 0.5 * d_r, 0.5 * q_u, 0.5 * q_v, 0.5 * q_r,
            0.5 * (m + a_u), 0.5 * (m + a_v), 0.5 * (m * x_g + a_vr), 0.5 * m, 0.5 * m * x_g,
            0.5 * a_u, 0.5 * a_v, 0.5 * a_vr,
        )
        gain = params.crossflow_gain
        return cls(m, x_g, i_co, packed, _crossflow_coefficients(gain, a, h, n),
                   _crossflow_coefficients(0.5 * gain, a, h, n))

    @property
    def mass_matrix(self) -> tuple[float, float, float, float]:
        """(M11, M22, M23, M33) of M = M_RB + M_A (M12 = M13 = 0)."""
        return self.packed[5:9]


def _crossflow_coefficients(gain: float, a: float, h: float, n: int) -> tuple[float, ...]:
    """(a, h, n + 1, then ``gain`` times: the power sums T_k = sum_i x_i^k for k = 0..3, and
    the coefficients of 2 sum_{i < m} x_i^k as polynomials in m (Horner order), k = 0..3)."""
    points = [a + i * h for i in range(n + 1)]
    totals = tuple(math.fsum(x**k for x in points) for k in range(4))
    a2, a3, h2, h3 = a * a, a * a * a, h * h, h * h * h
    polynomials = (2.0, 2.0 * a - h, h,
                   2.0 * a2 - 2.0 * a * h + h2 / 3.0, 2.0 * a * h - h2, 2.0 * h2 / 3.0,
                   2.0 * a3 - 3.0 * a2 * h + a * h2, 3.0 * a2 * h - 3.0 * a * h2 + 0.5 * h3,
                   2.0 * a * h2 - h3, 0.5 * h3)
    return (a, h, float(n + 1), *(gain * t for t in totals), *(gain * c for c in polynomials))


def crossflow_damping(k: tuple[float, ...], v_r, r, xp=FLOATS):
    """(D22, D23, D33) of the cross-flow damping matrix at (v_r, r) (``k``:
    `HydroCoefficients.crossflow`), so that D_cf (v_r, r) = -(Y_cf, N_cf) of the strip sum,
    without a loop over the strips.

    With s_i = sign(w_i) the sums needed are Q_k = sum_i s_i x_i^k. For r >= 0 the sign of
    w_i = v_r + x_i r changes once along the hull, at the point count m = ceil((-v_r - a r) /
    (h r)) clipped to [0, n + 1], so Q_k = sum_all x^k - 2 sum_{i < m} x_i^k, a polynomial in m.
    r < 0 follows from the grid's symmetry (x -> -x), which only flips D23.
    """
    a, h, count, t0, t1, t2, t3, c0, c11, c12, c21, c22, c23, c31, c32, c33, c34 = k
    ra = abs(r)
    m = xp.ceil(xp.minimum(xp.maximum((-v_r - a * ra) / (h * ra + _TINY), 0.0), count))
    q0 = t0 - c0 * m
    q1 = t1 - m * (c11 + m * c12)
    q2 = t2 - m * (c21 + m * (c22 + m * c23))
    q3 = t3 - m * (c31 + m * (c32 + m * (c33 + m * c34)))
    return (v_r * q0 + ra * q1, xp.copysign(1.0, r) * (v_r * q1 + ra * q2), v_r * q2 + ra * q3)


def kinetic_energy(coeffs: HydroCoefficients, u, v, r):
    """Kinetic energy 1/2 nu^T (M_RB + M_A) nu of vessel and entrained water (J)."""
    m11, m22, m23, m33 = coeffs.mass_matrix
    return 0.5 * (m11 * u * u + m22 * v * v + 2.0 * m23 * v * r + m33 * r * r)


def step_body_velocity(coeffs: HydroCoefficients, u, v, r, psi, tau, current, dt: float,
                       midpoint=None, xp=FLOATS):
    """Body velocity over ground (u', v', r') after one step of ``dt`` seconds.

    ``psi`` is the heading (rad) at the start of the step, ``tau`` the body-frame force and
    moment (N, N, N m) over the step, ``current`` the world-frame current (east, north) in m/s,
    or None for still water, and ``midpoint`` a second-order estimate (u*, v*, r*) of the
    velocity in the middle of the step, or None to make one with a predictor pass. Any argument
    but ``dt`` may be an array of shape (N,) with ``xp=numpy``.
    """
    if midpoint is None:
        predicted = midpoint_step(coeffs, u, v, r, psi, tau, current, dt, (u, v, r), xp)
        midpoint = tuple(0.5 * (a + b) for a, b in zip((u, v, r), predicted, strict=True))
    return midpoint_step(coeffs, u, v, r, psi, tau, current, dt, midpoint, xp)


def midpoint_step(coeffs: HydroCoefficients, u, v, r, psi, tau, current, dt: float, midpoint,
                  xp=FLOATS):
    """`step_body_velocity` with its midpoint estimate given: the midpoint rule with K and f
    frozen at ``midpoint`` (u*, v*, r*), solved for (u', v', r')."""
    (m, mxg, a_u, a_v, a_vr, m11, m22, m23, m33, hd_u, hd_v, hd_r, hq_u, hq_v, hq_r,
     hm11, hm22, hm23, hm, hmxg, ha_u, ha_v, ha_vr) = coeffs.packed
    tau_u, tau_v, tau_r = tau
    inv_dt = 1.0 / dt
    m11, m22, m23, m33 = m11 * inv_dt, m22 * inv_dt, m23 * inv_dt, m33 * inv_dt
    us, vs, rs = midpoint
    if current is None:
        ur, vr = us, vs
        hpx = hm11 * us  # half the total momentum (body x, y)
        hpy = hm22 * vs + hm23 * rs
    else:
        heading = psi + 0.5 * dt * rs
        c, s = xp.cos(heading), xp.sin(heading)
        uc, vc = c * current[0] + s * current[1], c * current[1] - s * current[0]
        ur, vr = us - uc, vs - vc
        hpx = hm * us + ha_u * ur
        hpy = hm * vs + hmxg * rs + ha_v * vr + ha_vr * rs
    h22, h23, h33 = crossflow_damping(coeffs.half_crossflow, vr, rs, xp)
    h1 = hd_u + hq_u * abs(ur)  # half the damping matrix
    h2 = hd_v + hq_v * abs(vr) + h22
    h3 = hd_r + hq_r * abs(rs) + h33
    a00 = m11 + h1
    a11 = m22 + h2
    a12 = m23 + hpx + h23
    a21 = m23 - hpx + h23
    a22 = m33 + h3
    b0 = (m11 - h1) * u + hpy * r + tau_u
    b1 = (m22 - h2) * v + (m23 - hpx - h23) * r + tau_v
    b2 = (m23 + hpx - h23) * v + (m33 - h3) * r - hpy * u + tau_r
    if current is not None:
        pxa, pya = a_u * ur, a_v * vr + a_vr * rs  # added-mass momentum (body x, y)
        b0 = b0 + a_u * rs * vc + 2.0 * h1 * uc
        b1 = b1 - a_v * rs * uc + 2.0 * h2 * vc
        b2 = b2 - a_vr * rs * uc + pya * uc - pxa * vc + 2.0 * h23 * vc
    g = hpy / a00  # eliminate u' (row 0: a00 u' - hpy r' = b0), then Cramer on (v', r')
    a22 = a22 + g * hpy
    b2 = b2 - g * b0
    det = a11 * a22 - a12 * a21
    v1 = (b1 * a22 - a12 * b2) / det
    r1 = (a11 * b2 - a21 * b1) / det
    return (b0 + hpy * r1) / a00, v1, r1
