"""ORCA: RVO2's ``Agent::computeNewVelocity`` (agents only, no obstacle lines), compiled.

Reference: J. van den Berg, S. J. Guy, M. Lin and D. Manocha, "Reciprocal n-Body Collision
Avoidance", Robotics Research (ISRR 2009), Springer Tracts in Advanced Robotics 70, 2011,
pp. 3-19. The functions below follow the authors' RVO2 C++ library line by line, in double
precision: `orca_lines` (the half-planes of the neighbours), `linear_program1/2/3`, and
`new_velocity` for one agent of one crowd. Neighbours are RVO2's: the agents closer than
``neighbor_dist`` (strictly), nearest first (ties by lower index), at most ``max_neighbors``.
One deviation: two coincident agents with equal velocities (w = 0, where RVO2 divides by zero
and returns NaN) push apart along x, the lower index towards +x.

`step` is the public entry point: B independent crowds of n agents, one ORCA step each, as
RVO2's ``doStep``; a crowd's result does not depend on the others. Checked against RVO2's own
vectors (``tests/data/rvo2_reference_vectors.json``).

A line is a row (point x, point y, direction x, direction y); vectors are (x, y) pairs. The
per-agent functions are inlined into their callers (``inline="always"``): compiled apart, the
array views they pass each cost reference counting, which took half of a crowd's step. Their
callers compile them under numpy's error model: every division here is by a length, a
determinant or a horizon checked (or configured) to be nonzero, and numba's default zero test
before each division took 40% of a crowd's step (an unchecked zero would give inf or NaN, as in
RVO2's C++, instead of raising).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from usv_mujoco.world.orca_arguments import Agents, StepSettings, validate

__all__ = ["RVO2_EPSILON", "Agents", "Crowds", "OrcaSettings", "StepSettings", "Workspace",
           "new_velocity", "step", "workspace"]

RVO2_EPSILON = 0.00001
"""Parallel-line threshold of RVO2 (``RVO_EPSILON``)."""


@njit(cache=True, inline="always")
def det(ax: float, ay: float, bx: float, by: float) -> float:
    """The 2-D cross product a x b (RVO2's ``det``)."""
    return ax * by - ay * bx


class Workspace(NamedTuple):
    """Scratch arrays for `new_velocity` in a crowd of n (`workspace`)."""

    found: np.ndarray
    """Neighbour indices (n,)."""
    dist: np.ndarray
    """Their squared distances (n,)."""
    lines: np.ndarray
    """ORCA lines (n, 4)."""
    result: np.ndarray
    """The new velocity (2,)."""


@njit(cache=True)
def workspace(n: int) -> Workspace:
    """A `Workspace` for a crowd of ``n``."""
    return Workspace(np.empty(n, dtype=np.int64), np.empty(n), np.empty((n, 4)), np.empty(2))


@njit(cache=True, inline="always")
def neighbours(positions, agent: int, neighbor_dist: float, max_neighbors: int, found,
               dist) -> np.ndarray:
    """Indices of ``agent``'s neighbours, nearest first (ties: lower index first), written into
    ``found`` (with their squared distances in ``dist``); returns the part of ``found`` used."""
    range_sq = neighbor_dist * neighbor_dist
    px, py = positions[agent, 0], positions[agent, 1]
    count = 0
    for j in range(len(positions)):
        if j == agent:
            continue
        dx, dy = positions[j, 0] - px, positions[j, 1] - py
        dist_sq = dx * dx + dy * dy
        if not dist_sq < range_sq:
            continue
        k = count  # insertion sort: strictly nearer agents move ahead
        while k > 0 and dist_sq < dist[k - 1]:
            found[k], dist[k] = found[k - 1], dist[k - 1]
            k -= 1
        found[k], dist[k] = j, dist_sq
        count += 1
    return found[:min(count, max_neighbors)]


@njit(cache=True, inline="always")
def orca_lines(positions, velocities, radii, agent: int, others,
               horizons: tuple[float, float], responsibility: float, buffer) -> np.ndarray:
    """The ORCA half-plane of ``agent`` against each of ``others``, (len(others), 4), written
    into the first rows of ``buffer``; ``horizons``: (time horizon, time step) in s."""
    time_horizon, time_step = horizons
    lines = buffer[:len(others)]
    inv_time_horizon = 1.0 / time_horizon
    vx, vy = velocities[agent, 0], velocities[agent, 1]
    for i in range(len(others)):
        other = others[i]
        rel_px = positions[other, 0] - positions[agent, 0]
        rel_py = positions[other, 1] - positions[agent, 1]
        rel_vx, rel_vy = vx - velocities[other, 0], vy - velocities[other, 1]
        dist_sq = rel_px * rel_px + rel_py * rel_py
        combined_radius = radii[agent] + radii[other]
        combined_radius_sq = combined_radius * combined_radius
        if dist_sq > combined_radius_sq:  # no collision
            wx = rel_vx - inv_time_horizon * rel_px
            wy = rel_vy - inv_time_horizon * rel_py
            w_length_sq = wx * wx + wy * wy
            dot_product1 = wx * rel_px + wy * rel_py
            if dot_product1 < 0.0 and dot_product1 * dot_product1 > (
                    combined_radius_sq * w_length_sq):  # project on the cut-off circle
                w_length = math.sqrt(w_length_sq)
                unit_wx, unit_wy = wx / w_length, wy / w_length
                dx, dy = unit_wy, -unit_wx
                scale = combined_radius * inv_time_horizon - w_length
                ux, uy = scale * unit_wx, scale * unit_wy
            else:  # project on a leg
                leg = math.sqrt(dist_sq - combined_radius_sq)
                if det(rel_px, rel_py, wx, wy) > 0.0:  # left leg
                    dx = (rel_px * leg - rel_py * combined_radius) / dist_sq
                    dy = (rel_px * combined_radius + rel_py * leg) / dist_sq
                else:  # right leg
                    dx = -(rel_px * leg + rel_py * combined_radius) / dist_sq
                    dy = -(-rel_px * combined_radius + rel_py * leg) / dist_sq
                dot_product2 = rel_vx * dx + rel_vy * dy
                ux, uy = dot_product2 * dx - rel_vx, dot_product2 * dy - rel_vy
        else:  # collision: project on the cut-off circle of time_step
            inv_time_step = 1.0 / time_step
            wx = rel_vx - inv_time_step * rel_px
            wy = rel_vy - inv_time_step * rel_py
            w_length = math.sqrt(wx * wx + wy * wy)
            if w_length > 0.0:
                unit_wx, unit_wy = wx / w_length, wy / w_length
            else:  # coincident, same velocity: apart along x
                unit_wx, unit_wy = (1.0 if agent < other else -1.0), 0.0
            dx, dy = unit_wy, -unit_wx
            scale = combined_radius * inv_time_step - w_length
            ux, uy = scale * unit_wx, scale * unit_wy
        lines[i, 0] = vx + responsibility * ux
        lines[i, 1] = vy + responsibility * uy
        lines[i, 2], lines[i, 3] = dx, dy
    return lines


@njit(cache=True, inline="always")
def linear_program1(lines, line_no: int, radius: float, opt_x: float, opt_y: float,
                    direction_opt: bool, result) -> bool:
    """Optimise on line ``line_no`` within the disc and lines [0, line_no); False: infeasible."""
    px, py, dx, dy = lines[line_no, 0], lines[line_no, 1], lines[line_no, 2], lines[line_no, 3]
    dot_product = px * dx + py * dy
    discriminant = dot_product * dot_product + radius * radius - (px * px + py * py)
    if discriminant < 0.0:
        return False  # the disc fully invalidates the line
    sqrt_discriminant = math.sqrt(discriminant)
    t_left = -dot_product - sqrt_discriminant
    t_right = -dot_product + sqrt_discriminant
    for i in range(line_no):
        qx, qy, ex, ey = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        denominator = det(dx, dy, ex, ey)
        numerator = det(ex, ey, px - qx, py - qy)
        if abs(denominator) <= RVO2_EPSILON:  # parallel lines
            if numerator < 0.0:
                return False
            continue
        t = numerator / denominator
        if denominator >= 0.0:
            t_right = min(t_right, t)  # line i bounds line_no on the right
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False
    if direction_opt:  # optimise direction
        t = t_right if opt_x * dx + opt_y * dy > 0.0 else t_left
    else:  # optimise the closest point
        t = dx * (opt_x - px) + dy * (opt_y - py)
        if t < t_left:
            t = t_left
        elif t > t_right:
            t = t_right
    result[0], result[1] = px + t * dx, py + t * dy
    return True


@njit(cache=True, inline="always")
def linear_program2(lines, radius: float, opt_x: float, opt_y: float, direction_opt: bool,
                    result) -> int:
    """The velocity in the disc closest to ``opt`` (or furthest along it, ``direction_opt``)
    that satisfies every line, in ``result``; the number of lines it got through."""
    if direction_opt:  # opt is a unit direction
        result[0], result[1] = opt_x * radius, opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        length = math.sqrt(opt_x * opt_x + opt_y * opt_y)
        result[0], result[1] = opt_x / length * radius, opt_y / length * radius
    else:
        result[0], result[1] = opt_x, opt_y
    for i in range(len(lines)):
        if det(lines[i, 2], lines[i, 3], lines[i, 0] - result[0], lines[i, 1] - result[1]) > 0.0:
            # result violates line i
            before_x, before_y = result[0], result[1]
            if not linear_program1(lines, i, radius, opt_x, opt_y, direction_opt, result):
                result[0], result[1] = before_x, before_y
                return i
    return len(lines)


@njit(cache=True, inline="always")
def linear_program3(lines, begin_line: int, radius: float, result) -> None:
    """The velocity that least violates the lines from ``begin_line`` on, in ``result``."""
    distance = 0.0
    candidate = np.empty(2)
    for i in range(begin_line, len(lines)):
        px, py, dx, dy = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        if det(dx, dy, px - result[0], py - result[1]) > distance:
            # result does not satisfy line i's constraint: project the lines before it
            projected = np.empty((i, 4))
            count = 0
            for j in range(i):
                qx, qy, ex, ey = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
                determinant = det(dx, dy, ex, ey)
                if abs(determinant) <= RVO2_EPSILON:  # line i and line j are parallel
                    if dx * ex + dy * ey > 0.0:
                        continue  # in the same direction
                    point_x, point_y = 0.5 * (px + qx), 0.5 * (py + qy)
                else:
                    s = det(ex, ey, px - qx, py - qy) / determinant
                    point_x, point_y = px + s * dx, py + s * dy
                nx, ny = ex - dx, ey - dy
                length = math.sqrt(nx * nx + ny * ny)
                projected[count, 0], projected[count, 1] = point_x, point_y
                projected[count, 2], projected[count, 3] = nx / length, ny / length
                count += 1
            candidate[0], candidate[1] = result[0], result[1]
            if linear_program2(projected[:count], radius, -dy, dx, True,
                               candidate) == count:
                result[0], result[1] = candidate[0], candidate[1]
            # else: in principle impossible, floating-point error: keep the result
            distance = det(dx, dy, px - result[0], py - result[1])


@njit(cache=True, inline="always")
def new_velocity(crowd: Agents, agent: int, settings: StepSettings,
                 scratch: Workspace) -> tuple[float, float]:
    """RVO2's new velocity of ``agent`` in a ``crowd`` under ``settings``; ``scratch``: the
    crowd's `workspace`."""
    positions, result = crowd.positions, scratch.result
    others = neighbours(positions, agent, settings.neighbor_dist, settings.max_neighbors,
                        scratch.found, scratch.dist)
    lines = orca_lines(positions, crowd.velocities, crowd.radii, agent, others,
                       (settings.time_horizon, settings.time_step), settings.responsibility,
                       scratch.lines)
    speed = crowd.max_speeds[agent]
    pref_x, pref_y = crowd.pref_velocities[agent, 0], crowd.pref_velocities[agent, 1]
    line_fail = linear_program2(lines, speed, pref_x, pref_y, False, result)
    if line_fail < len(lines):
        linear_program3(lines, line_fail, speed, result)
    return result[0], result[1]


@njit(cache=True, error_model="numpy")
def _step_crowds(crowds: Agents, settings: StepSettings, agents, new_velocities) -> None:
    """`new_velocity` of ``agents`` in each of the B ``crowds`` (arrays with a leading B
    axis), under ``settings`` whose horizons and responsibilities are (B, n)."""
    scratch = workspace(crowds.positions.shape[1])
    for b in range(crowds.positions.shape[0]):
        crowd = Agents(crowds.positions[b], crowds.velocities[b], crowds.radii[b],
                       crowds.max_speeds[b], crowds.pref_velocities[b])
        for k in range(len(agents)):
            agent = agents[k]
            vx, vy = new_velocity(
                crowd, agent,
                StepSettings(settings.time_step, settings.time_horizon[b, agent],
                             settings.neighbor_dist, settings.max_neighbors,
                             settings.responsibility[b, agent]), scratch)
            new_velocities[b, k, 0], new_velocities[b, k, 1] = vx, vy


@dataclasses.dataclass(frozen=True)
class Crowds:
    """B independent crowds of n agents: what RVO2 holds of each agent."""

    positions: ArrayLike
    """(B, n, 2) m."""
    velocities: ArrayLike
    """(B, n, 2) m/s."""
    radii: ArrayLike
    """(n,) or (B, n) m, >= 0."""
    max_speeds: ArrayLike
    """(n,) or (B, n) m/s, >= 0."""
    pref_velocities: ArrayLike
    """(B, n, 2) m/s."""


@dataclasses.dataclass(frozen=True)
class OrcaSettings:
    """RVO2's simulation settings of a step."""

    time_step: float
    """Step length (s), > 0 (also the horizon used for already-colliding pairs)."""
    time_horizon: float | ArrayLike
    """ORCA time horizon (s), > 0: a scalar, (n,) or (B, n)."""
    neighbor_dist: float
    """Only agents closer than this (strictly) are neighbours (m), >= 0."""
    max_neighbors: int
    """At most this many (nearest) neighbours per agent, integer >= 0."""
    responsibilities: ArrayLike | None = None
    """Optional (n,) or (B, n) share of each avoidance an agent takes, in (0, 1]; None: 0.5,
    reciprocal ORCA, exactly as RVO2."""


def step(crowds: Crowds, settings: OrcaSettings,
         agents: int | tuple[int, ...] | list[int] | None = None, *,
         check: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Advance B independent ``crowds`` of n agents by one ORCA step under ``settings``,
    exactly as RVO2's doStep.

    ``agents``: optional agent indices (an int or a sequence) whose new velocity is computed
    (the others still act as neighbours); default all n. ``check``: validate every argument
    (the default); callers that build the arguments themselves pass False.

    Returns ``(new_velocities, new_positions)``, new (B, m, 2) float arrays, where m = n, or
    m = len(agents) (in that order) when ``agents`` is given; ``new_positions = positions +
    new_velocities * time_step``. Inputs are not modified.

    Raises ValueError (only with check=True) when an argument has the wrong shape or type, is
    NaN/inf or out of range; the message names the argument.
    """
    if check:
        given, checked, agents = validate(crowds, settings, agents)
    else:
        given = Agents(*(np.asarray(a, np.float64) for a in (
            crowds.positions, crowds.velocities, crowds.radii, crowds.max_speeds,
            crowds.pref_velocities)))
        checked = StepSettings(float(settings.time_step), settings.time_horizon,
                               float(settings.neighbor_dist), int(settings.max_neighbors),
                               settings.responsibilities)
        if agents is not None:
            agents = ((int(agents),) if isinstance(agents, numbers.Integral)
                      else tuple(int(a) for a in agents))
    crowd = given.positions.shape[:2]  # (B, n)
    chosen = np.arange(crowd[1]) if agents is None else np.asarray(agents, dtype=np.int64)
    new_vel = np.empty((crowd[0], len(chosen), 2))
    shares = 0.5 if checked.responsibility is None else checked.responsibility
    _step_crowds(
        given._replace(radii=np.broadcast_to(given.radii, crowd),
                       max_speeds=np.broadcast_to(given.max_speeds, crowd)),
        checked._replace(
            time_horizon=np.broadcast_to(np.asarray(checked.time_horizon, np.float64), crowd),
            responsibility=np.broadcast_to(np.asarray(shares, np.float64), crowd)),
        chosen, new_vel)
    return new_vel, given.positions[:, chosen] + new_vel * checked.time_step
