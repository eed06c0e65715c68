"""Optimal Reciprocal Collision Avoidance (ORCA) for disc agents, without static obstacles.

Reference: J. van den Berg, S. J. Guy, M. Lin and D. Manocha, "Reciprocal n-Body Collision
Avoidance", Robotics Research (ISRR 2009), Springer Tracts in Advanced Robotics 70, 2011,
pp. 3-19. This module follows the authors' RVO2 C++ library (``Agent::computeNewVelocity``,
``linearProgram1/2/3``) step for step, in double precision.

Algorithm, per call of :func:`step` (every agent is updated from the state at the start of
the step):

1. Neighbours of agent A are the other agents B with ``|p_B - p_A|^2 < neighbor_dist^2``,
   nearest first, at most ``max_neighbors`` of them.
2. For each neighbour, the velocity obstacle VO_{A|B} (relative velocities that lead to a
   collision within ``time_horizon``) is a cone truncated by a cut-off circle. Let ``u`` be
   the smallest change of the relative velocity ``v_A - v_B`` that takes it to the boundary of
   VO (projection on the cut-off circle or on a leg of the cone). If the agents already overlap,
   the cut-off circle of time ``time_step`` is used instead, so they separate within one step.
   A takes half the responsibility: the ORCA half-plane is bounded by the line through
   ``v_A + u / 2`` perpendicular to ``u``, and its permitted side is the one ``u`` points to.
3. The new velocity is the point of the intersection of the half-planes and the disc of
   radius ``max_speed`` that is closest to ``pref_velocity``: an incremental (Seidel-style, lines
   in neighbour order) 2-D linear program (:func:`linear_program_2`, with
   :func:`linear_program_1` solving on one line).
4. If that intersection is empty (dense crowds), :func:`linear_program_3` instead finds the
   velocity that minimises the largest distance by which any half-plane is violated.
5. Every agent then moves by ``new_velocity * time_step``.

A line is a tuple ``(point_x, point_y, direction_x, direction_y)`` with a unit direction; the
permitted half-plane lies to its left (``det(direction, v - point) <= 0`` is satisfied).
The linear programs work on plain Python floats: for the handful of agents of an RL
environment this is much faster than numpy on tiny arrays.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "RVO2_EPSILON",
    "Line",
    "linear_program_1",
    "linear_program_2",
    "linear_program_3",
    "orca_line",
    "step",
]

RVO2_EPSILON = 0.00001
"""Parallel-line threshold of RVO2 (``RVO_EPSILON``)."""

Line = tuple[float, float, float, float]
"""(point_x, point_y, direction_x, direction_y); the permitted side is left of the direction."""


# --------------------------------------------------------------------------------------------
# ORCA half-plane
# --------------------------------------------------------------------------------------------


def orca_line(
    rel_px: float,
    rel_py: float,
    rel_vx: float,
    rel_vy: float,
    combined_radius: float,
    inv_time_horizon: float,
    inv_time_step: float,
    vx: float,
    vy: float,
    tie_sign: float = 1.0,
    responsibility: float = 0.5,
) -> Line:
    """ORCA line of agent A induced by neighbour B, as in RVO2's ``computeNewVelocity``.

    ``rel_p = p_B - p_A``, ``rel_v = v_A - v_B``, ``(vx, vy) = v_A``. ``responsibility`` is
    the share of the avoidance A takes: 0.5 is reciprocal ORCA (RVO2), 1.0 treats B as a
    non-reacting moving obstacle. ``tie_sign`` (+1 or -1,
    opposite for A and B) only matters in the degenerate collision case ``rel_v == rel_p /
    time_step`` (e.g. coincident agents moving identically), where RVO2 divides by zero and
    returns NaN; it then picks opposite push directions along x so the agents separate.
    """
    dist_sq = rel_px * rel_px + rel_py * rel_py
    combined_radius_sq = combined_radius * combined_radius

    if dist_sq > combined_radius_sq:
        # No collision. w: vector from the cut-off centre to the relative velocity.
        wx = rel_vx - inv_time_horizon * rel_px
        wy = rel_vy - inv_time_horizon * rel_py
        w_length_sq = wx * wx + wy * wy
        dot1 = wx * rel_px + wy * rel_py

        if dot1 < 0.0 and dot1 * dot1 > combined_radius_sq * w_length_sq:
            # Project on the cut-off circle.
            w_length = math.sqrt(w_length_sq)
            ux_unit = wx / w_length
            uy_unit = wy / w_length
            dx, dy = uy_unit, -ux_unit
            scale = combined_radius * inv_time_horizon - w_length
            ux, uy = scale * ux_unit, scale * uy_unit
        else:
            # Project on the legs of the cone.
            leg = math.sqrt(dist_sq - combined_radius_sq)
            if rel_px * wy - rel_py * wx > 0.0:
                # Left leg.
                dx = (rel_px * leg - rel_py * combined_radius) / dist_sq
                dy = (rel_px * combined_radius + rel_py * leg) / dist_sq
            else:
                # Right leg.
                dx = -(rel_px * leg + rel_py * combined_radius) / dist_sq
                dy = -(-rel_px * combined_radius + rel_py * leg) / dist_sq
            dot2 = rel_vx * dx + rel_vy * dy
            ux = dot2 * dx - rel_vx
            uy = dot2 * dy - rel_vy
    else:
        # Collision: project on the cut-off circle of time time_step.
        wx = rel_vx - inv_time_step * rel_px
        wy = rel_vy - inv_time_step * rel_py
        w_length = math.sqrt(wx * wx + wy * wy)
        if w_length > 0.0:
            ux_unit = wx / w_length
            uy_unit = wy / w_length
        else:  # coincident agents with equal velocities: RVO2 yields NaN here
            ux_unit, uy_unit = tie_sign, 0.0
        dx, dy = uy_unit, -ux_unit
        scale = combined_radius * inv_time_step - w_length
        ux, uy = scale * ux_unit, scale * uy_unit

    return (vx + responsibility * ux, vy + responsibility * uy, dx, dy)


# --------------------------------------------------------------------------------------------
# Linear programs (RVO2's linearProgram1/2/3)
# --------------------------------------------------------------------------------------------


def linear_program_1(
    lines: list[Line],
    line_no: int,
    radius: float,
    opt_x: float,
    opt_y: float,
    direction_opt: bool,
) -> tuple[float, float] | None:
    """Optimise on line ``line_no`` subject to lines ``[0, line_no)`` and the speed disc.

    Returns the optimum, or ``None`` if the feasible part of the line is empty. With
    ``direction_opt`` the objective is the direction ``opt``, else the point closest to ``opt``.
    """
    px, py, dx, dy = lines[line_no]
    dot = px * dx + py * dy
    discriminant = dot * dot + radius * radius - (px * px + py * py)
    if discriminant < 0.0:
        return None  # the speed disc fully invalidates this line
    sqrt_disc = math.sqrt(discriminant)
    t_left = -dot - sqrt_disc
    t_right = -dot + sqrt_disc

    for i in range(line_no):
        qx, qy, ex, ey = lines[i]
        denominator = dx * ey - dy * ex
        numerator = ex * (py - qy) - ey * (px - qx)
        if abs(denominator) <= RVO2_EPSILON:
            # (Almost) parallel lines.
            if numerator < 0.0:
                return None
            continue
        t = numerator / denominator
        if denominator >= 0.0:
            t_right = min(t_right, t)  # line i bounds this line on the right
        else:
            t_left = max(t_left, t)  # line i bounds this line on the left
        if t_left > t_right:
            return None

    if direction_opt:
        t = t_right if opt_x * dx + opt_y * dy > 0.0 else t_left
    else:
        t = dx * (opt_x - px) + dy * (opt_y - py)
        if t < t_left:
            t = t_left
        elif t > t_right:
            t = t_right
    return (px + t * dx, py + t * dy)


def linear_program_2(
    lines: list[Line],
    radius: float,
    opt_x: float,
    opt_y: float,
    direction_opt: bool,
) -> tuple[int, float, float]:
    """Optimise over the half-planes ``lines`` and the disc of ``radius``.

    Returns ``(n_ok, x, y)``: ``n_ok == len(lines)`` on success; otherwise line ``n_ok`` made the
    program infeasible and ``(x, y)`` is the optimum over lines ``[0, n_ok)``.
    """
    if direction_opt:
        # opt is a unit vector here.
        rx, ry = opt_x * radius, opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        norm = math.sqrt(opt_x * opt_x + opt_y * opt_y)
        rx, ry = opt_x / norm * radius, opt_y / norm * radius
    else:
        rx, ry = opt_x, opt_y

    for i, (px, py, dx, dy) in enumerate(lines):
        if dx * (py - ry) - dy * (px - rx) > 0.0:
            # The current result violates constraint i: re-optimise on line i.
            result = linear_program_1(lines, i, radius, opt_x, opt_y, direction_opt)
            if result is None:
                return i, rx, ry
            rx, ry = result
    return len(lines), rx, ry


def linear_program_3(
    lines: list[Line],
    num_obst_lines: int,
    begin_line: int,
    radius: float,
    rx: float,
    ry: float,
) -> tuple[float, float]:
    """Fallback when :func:`linear_program_2` fails at ``begin_line``.

    Starting from ``(rx, ry)``, minimises the largest violation of the lines from
    ``num_obst_lines`` on (the first ``num_obst_lines`` lines stay hard constraints).
    """
    distance = 0.0
    for i in range(begin_line, len(lines)):
        pix, piy, dix, diy = lines[i]
        if dix * (piy - ry) - diy * (pix - rx) <= distance:
            continue
        # The result violates line i by more than the current worst violation.
        proj_lines: list[Line] = list(lines[:num_obst_lines])
        for j in range(num_obst_lines, i):
            pjx, pjy, djx, djy = lines[j]
            determinant = dix * djy - diy * djx
            if abs(determinant) <= RVO2_EPSILON:
                # Parallel lines.
                if dix * djx + diy * djy > 0.0:
                    continue  # same direction
                qx = 0.5 * (pix + pjx)
                qy = 0.5 * (piy + pjy)
            else:
                s = (djx * (piy - pjy) - djy * (pix - pjx)) / determinant
                qx = pix + s * dix
                qy = piy + s * diy
            ex, ey = djx - dix, djy - diy
            norm = math.sqrt(ex * ex + ey * ey)
            proj_lines.append((qx, qy, ex / norm, ey / norm))

        n_ok, x, y = linear_program_2(proj_lines, radius, -diy, dix, True)
        if n_ok == len(proj_lines):
            rx, ry = x, y
        # else: floating-point failure; keep the previous result, as RVO2 does.
        distance = dix * (piy - ry) - diy * (pix - rx)
    return rx, ry


# --------------------------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------------------------


def _to_float(name: str, value: ArrayLike, desc: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real-valued array of shape {desc}") from exc


def _check_values(name: str, values: list[float], minimum: float | None, strict: bool) -> None:
    """Raise unless every value is finite and ``>= minimum`` (``> minimum`` if strict).

    Pure Python on the (few) values: numpy's reductions cost microseconds each on tiny arrays.
    """
    if not all(map(math.isfinite, values)):
        raise ValueError(f"{name} must contain only finite values (no NaN or inf)")
    if minimum is not None and values:
        low = min(values)
        if low < minimum or (strict and low == minimum):
            op = ">" if strict else ">="
            raise ValueError(f"{name} must be {op} {minimum:g}, got a value of {low!r}")


def _float_list(
    name: str,
    value: ArrayLike,
    shape: tuple[int, ...],
    desc: str,
    minimum: float | None = None,
    strict: bool = False,
) -> list[float]:
    """Validated array ``value`` of the given shape, flattened to a list of floats."""
    arr = _to_float(name, value, desc)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {desc}, got shape {arr.shape}")
    values = arr.ravel().tolist()
    _check_values(name, values, minimum, strict)
    return values


def _real_scalar(name: str, value: object, minimum: float, strict: bool) -> float:
    if type(value) is not float and type(value) is not int:  # fast path for the usual types
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value[()]
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ValueError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    _check_values(name, [x], minimum, strict)
    return x


def _max_neighbors(value: object) -> int:
    if type(value) is not int:
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value[()]
        ok = not isinstance(value, bool) and isinstance(value, numbers.Real)
        if ok and not isinstance(value, numbers.Integral):
            ok = math.isfinite(float(value)) and float(value).is_integer()
        if not ok:
            raise ValueError(f"max_neighbors must be an integer >= 0, got {value!r}")
    k = int(value)
    if k < 0:
        raise ValueError(f"max_neighbors must be an integer >= 0, got {k}")
    return k


def _time_horizons(value: ArrayLike | float, n: int) -> list[float]:
    if type(value) is float or type(value) is int or np.ndim(value) == 0:
        return [_real_scalar("time_horizon", value, 0.0, strict=True)] * n
    return _float_list("time_horizon", value, (n,), f"() or ({n},)", 0.0, strict=True)


# --------------------------------------------------------------------------------------------
# Simulation step
# --------------------------------------------------------------------------------------------


def _neighbors(
    i: int, xs: list[float], ys: list[float], range_sq: float, max_neighbors: int
) -> list[int]:
    """Indices of agent i's neighbours, nearest first (ties: lower index first)."""
    if max_neighbors == 0:
        return []
    xi, yi = xs[i], ys[i]
    found = []
    for j in range(len(xs)):
        if j != i:
            dx, dy = xi - xs[j], yi - ys[j]
            dist_sq = dx * dx + dy * dy
            if dist_sq < range_sq:
                found.append((dist_sq, j))
    found.sort()
    return [j for _, j in found[:max_neighbors]]


def _arguments(positions, velocities, radii, max_speeds, pref_velocities, time_step,
               time_horizon, neighbor_dist, max_neighbors, responsibilities, check):
    """`step`'s arguments as flat float lists (validated when ``check``)."""
    if check:
        pos_arr = _to_float("positions", positions, "(n, 2)")
        if pos_arr.ndim != 2 or pos_arr.shape[1] != 2:
            raise ValueError(f"positions must have shape (n, 2), got shape {pos_arr.shape}")
        n = pos_arr.shape[0]
        pos = _float_list("positions", pos_arr, (n, 2), "(n, 2)")
        vel = _float_list("velocities", velocities, (n, 2), f"(n, 2) = ({n}, 2)")
        pref = _float_list("pref_velocities", pref_velocities, (n, 2), f"(n, 2) = ({n}, 2)")
        rad = _float_list("radii", radii, (n,), f"(n,) = ({n},)", minimum=0.0)
        vmax = _float_list("max_speeds", max_speeds, (n,), f"(n,) = ({n},)", minimum=0.0)
        dt = _real_scalar("time_step", time_step, 0.0, strict=True)
        horizons = _time_horizons(time_horizon, n)
        ndist = _real_scalar("neighbor_dist", neighbor_dist, 0.0, strict=False)
        k_max = _max_neighbors(max_neighbors)
    else:
        pos = np.asarray(positions, dtype=np.float64).ravel().tolist()
        n = len(pos) // 2
        vel = np.asarray(velocities, dtype=np.float64).ravel().tolist()
        pref = np.asarray(pref_velocities, dtype=np.float64).ravel().tolist()
        rad = np.asarray(radii, dtype=np.float64).tolist()
        vmax = np.asarray(max_speeds, dtype=np.float64).tolist()
        dt, ndist, k_max = float(time_step), float(neighbor_dist), int(max_neighbors)
        horizons = np.broadcast_to(np.asarray(time_horizon, dtype=np.float64), (n,)).tolist()
    if responsibilities is None:
        shares = [0.5] * n
    elif check:
        shares = _float_list("responsibilities", responsibilities, (n,), f"(n,) = ({n},)",
                             minimum=0.0, strict=True)
        if max(shares, default=0.0) > 1.0:
            raise ValueError(f"responsibilities must be in (0, 1], got {max(shares)}")
    else:
        shares = np.asarray(responsibilities, dtype=np.float64).tolist()

    return pos, vel, pref, rad, vmax, dt, horizons, ndist, k_max, shares


def step(
    positions: ArrayLike,
    velocities: ArrayLike,
    radii: ArrayLike,
    max_speeds: ArrayLike,
    pref_velocities: ArrayLike,
    time_step: float,
    time_horizon: float | ArrayLike,
    neighbor_dist: float,
    max_neighbors: int,
    *,
    responsibilities: ArrayLike | None = None,
    check: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance n agents by one ORCA step, exactly as RVO2's ``RVOSimulator::doStep``.

    Args:
        positions, velocities, pref_velocities: (n, 2) arrays [m], [m/s].
        radii, max_speeds: (n,) arrays, >= 0.
        time_step: step length [s], > 0 (also the horizon used for already-colliding pairs).
        time_horizon: ORCA time horizon [s], > 0; a scalar or one value per agent, shape (n,).
        neighbor_dist: only agents closer than this (strictly) are considered, >= 0.
        max_neighbors: at most this many (nearest) neighbours per agent, integer >= 0.
        responsibilities: optional (n,) share of each avoidance an agent takes, in (0, 1];
            the default 0.5 for every agent is reciprocal ORCA, exactly as RVO2.
        check: validate every argument (the default). Callers that build the arguments
            themselves every control step (obstacle traffic) pass False to skip the checks.

    Returns:
        ``(new_velocities, new_positions)``, both new (n, 2) float arrays, with
        ``new_positions = positions + new_velocities * time_step``. Inputs are not modified.

    Raises:
        ValueError: an argument has the wrong shape or type, is NaN/inf, or is out of range.
    """
    pos, vel, pref, rad, vmax, dt, horizons, ndist, k_max, shares = _arguments(
        positions, velocities, radii, max_speeds, pref_velocities, time_step, time_horizon,
        neighbor_dist, max_neighbors, responsibilities, check,
    )
    n = len(rad)
    xs, ys, vxs, vys = pos[0::2], pos[1::2], vel[0::2], vel[1::2]
    range_sq = ndist * ndist
    inv_dt = 1.0 / dt

    new_vel: list[float] = []
    new_pos: list[float] = []
    for i in range(n):
        xi, yi, vxi, vyi, ri = xs[i], ys[i], vxs[i], vys[i], rad[i]
        inv_tau = 1.0 / horizons[i]
        lines = [
            orca_line(
                xs[j] - xi,
                ys[j] - yi,
                vxi - vxs[j],
                vyi - vys[j],
                ri + rad[j],
                inv_tau,
                inv_dt,
                vxi,
                vyi,
                1.0 if i < j else -1.0,
                shares[i],
            )
            for j in _neighbors(i, xs, ys, range_sq, k_max)
        ]
        n_ok, rx, ry = linear_program_2(lines, vmax[i], pref[2 * i], pref[2 * i + 1], False)
        if n_ok < len(lines):
            rx, ry = linear_program_3(lines, 0, n_ok, vmax[i], rx, ry)
        new_vel += (rx, ry)
        new_pos += (xi + rx * dt, yi + ry * dt)

    out = np.array((new_vel, new_pos), dtype=np.float64).reshape(2, n, 2)
    return out[0], out[1]
