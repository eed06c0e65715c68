"""Batched ORCA: RVO2's ``computeNewVelocity`` for B independent crowds in one numpy call.

Reference: J. van den Berg, S. J. Guy, M. Lin and D. Manocha, "Reciprocal n-Body Collision
Avoidance", Robotics Research (ISRR 2009), Springer Tracts in Advanced Robotics 70, 2011,
pp. 3-19. This module follows the authors' RVO2 C++ library (``Agent::computeNewVelocity``,
``linearProgram1/2/3``) in double precision, vectorised over a leading batch axis B of
independent crowds and over the agents of each crowd: one call steps every environment's
obstacle traffic, and a single environment is a batch of one. The results for one crowd do not
depend on the other crowds of the batch (bit for bit). Checked against RVO2's own vectors
(``tests/data/rvo2_reference_vectors.json``) and against a scalar transcription of RVO2.

Layout: "lane-last". A lane is one (crowd b, computed agent a) pair, ``l = b * m + a``, with
``m = n`` or ``len(agents)``; ``L = B * m``. Every array has the lanes as its last, contiguous
axis (pairs ``(n, L)``, neighbour slots ``(K, L)``), so that reductions run over leading axes
and ops have long inner loops at large B. Vectors are component-first, ``(2, ...)``: x and y go
through one ufunc call and ``v[0]``, ``v[1]``, ``v[::-1]`` are free views.
``K = min(max_neighbors, n - 1)`` is the number of neighbour slots.

Per call (Python loops only over slot indices; everything else is whole-array):

1. For all (other agent j, lane) pairs: relative position, ``dist_sq``; neighbours are the pairs
   with ``dist_sq < neighbor_dist**2``, not self. No neighbour anywhere: done (clipped pref).
2. ORCA lines of all pairs, the three cases (cut-off circle, legs, collision with time_step)
   computed only where some valid pair needs them and merged with masks; then gathered into
   neighbour order (stable argsort: nearest first, ties by lower index, first K):
   ``lines (4, K, L)``, ``slot_ok (K, L)`` (a prefix of True per lane).
3. LP2. If the clipped preferred velocity violates no line in any lane: done. Otherwise, in
   RVO2's non-direction mode LP1 on line s depends only on lines ``[0, s]``, the disc and the
   preferred velocity -- not on the running result -- so for each slot s that some lane
   violates, LP1 is solved for all lanes at once; RVO2's sequential ``t_left = max(..)``,
   ``t_right = min(..)`` loop with early exit is a reduction over the earlier lines (both
   bounds are monotone, so "failed at some j" equals "failed at the end"). Lanes then take
   the LP1 point where they violate s, or record the failure (``begin = s``).
4. LP3 only if some lane is infeasible, on the compressed set of those lanes: for every line i,
   the projected lines ``(i, j < i)``, their direction-mode LP1 (a reduction over ``k < j``) and
   the direction-mode LP2 (a pass over j) are again independent of the running result, so
   they are computed for all i at once; only the "violated by more than the current distance"
   pass loops over i. As in RVO2 and the scalar code, a projected LP2 that fails through
   floating-point error keeps the previous result.
"""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike

from usv_mujoco.world.orca_arguments import validate

__all__ = ["RVO2_EPSILON", "step"]

RVO2_EPSILON = 0.00001
"""Parallel-line threshold of RVO2 (``RVO_EPSILON``)."""

_INF = np.inf
_FLIP = np.array([1.0, -1.0]).reshape(2, 1, 1)  # (x, y) -> (x, -y)
_OPT_FLIP = np.array([-1.0, 1.0]).reshape(2, 1, 1)  # (x, y) -> (-x, y)
_LEG_SIGN = _OPT_FLIP

_const_cache: dict = {}
_tri_cache: dict = {}


class _Consts:
    """Per (B, n, agents) constants, lane-last: a lane is (crowd b, agent a), l = b * m + a."""

    __slots__ = ("agents", "sel", "m", "lanes", "notself", "tie_unit", "lane_index")

    def __init__(self, b: int, n: int, agents: tuple[int, ...] | None) -> None:
        self.agents = agents
        if agents is None:
            idx = np.arange(n)
            self.sel: slice | np.ndarray = slice(None)
        else:
            idx = np.asarray(agents, dtype=np.intp).reshape(-1)
            if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
                self.sel = slice(int(idx[0]), int(idx[0]) + len(idx))
            else:
                self.sel = idx
        m = self.m = len(idx)
        self.lanes = b * m
        others = np.arange(n)[:, None, None]  # j
        me = np.broadcast_to(idx[None, None, :], (1, b, m))  # the lane's agent index
        self.notself = np.broadcast_to(others != me, (n, b, m)).reshape(n, b * m).copy()
        tie = np.broadcast_to(np.where(me < others, 1.0, -1.0), (n, b, m)).reshape(n, b * m)
        self.tie_unit = np.stack([tie, np.zeros_like(tie)])  # (2, n, L): RVO2's NaN case
        self.lane_index = np.arange(b * m)


def _consts(b: int, n: int, agents) -> _Consts:
    key = (b, n, agents)
    c = _const_cache.get(key)
    if c is None:
        if len(_const_cache) > 512:
            _const_cache.clear()
        c = _const_cache[key] = _Consts(b, n, agents)
    return c


def _tri(k: int) -> np.ndarray:
    """``tri[i, j] = j < i`` of shape (k, k, 1) (a trailing lane axis)."""
    t = _tri_cache.get(k)
    if t is None:
        t = _tri_cache[k] = np.tri(k, k, -1, dtype=bool)[:, :, None]
    return t


_radii_cache: dict = {}


def _combined_radii(rad: np.ndarray, c: _Consts, b: int, n: int):
    """``r_a(l) + r_j`` and its square, (n, L). Shared (n,) radii (the usual case: the same
    every step) are cached by value."""
    key = None
    if rad.ndim == 1:
        key = (rad.tobytes(), b, n, c.agents)
        hit = _radii_cache.get(key)
        if hit is not None:
            return hit
    comb_r = np.empty((n, b, c.m))
    np.add(rad[..., c.sel], rad.T[:, :, None] if rad.ndim == 2 else rad[:, None, None],
           out=comb_r)
    comb_r = comb_r.reshape(n, c.lanes)
    out = (comb_r, comb_r * comb_r)
    if key is not None:
        if len(_radii_cache) > 256:
            _radii_cache.clear()
        for a in out:
            a.flags.writeable = False
        _radii_cache[key] = out
    return out


def _lanes(x: np.ndarray, sel, b: int, m: int) -> np.ndarray:
    """Per-agent (n,) or (B, n) values of the computed agents as a lane vector (B * m,)."""
    xs = x[..., sel]
    if xs.ndim == 2:
        return xs.reshape(-1)
    if b == 1:
        return xs
    out = np.empty((b, m))
    out[...] = xs
    return out.reshape(-1)


# --------------------------------------------------------------------------------------------
# The step
# --------------------------------------------------------------------------------------------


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
    responsibilities: ArrayLike | None = None,
    agents: int | tuple[int, ...] | list[int] | None = None,
    *,
    check: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance B independent crowds of n agents by one ORCA step, exactly as RVO2's doStep.

    Args:
        positions, velocities, pref_velocities: (B, n, 2) arrays [m], [m/s].
        radii, max_speeds: (n,) or (B, n) arrays, >= 0.
        time_step: step length [s], > 0 (also the horizon used for already-colliding pairs).
        time_horizon: ORCA time horizon [s], > 0: a scalar, (n,) or (B, n).
        neighbor_dist: only agents closer than this (strictly) are neighbours, >= 0.
        max_neighbors: at most this many (nearest) neighbours per agent, integer >= 0.
        responsibilities: optional (n,) or (B, n) share of each avoidance an agent takes, in
            (0, 1]; the default 0.5 is reciprocal ORCA, exactly as RVO2.
        agents: optional agent indices (an int or a sequence) whose new velocity is computed
            (the others still act as neighbours). Default: all n.
        check: validate every argument (the default); hot loops that build the arguments
            themselves pass False.

    Returns:
        ``(new_velocities, new_positions)``, new (B, m, 2) float arrays, where m = n, or
        m = len(agents) (in that order) when ``agents`` is given; ``new_positions =
        positions + new_velocities * time_step``. Inputs are not modified.

    Raises:
        ValueError (only with check=True): an argument has the wrong shape or type, is NaN/inf,
        or is out of range; the message names the argument.
    """
    if check:
        (pos, vel, rad, vmax, pref, dt, tau, ndist, k_max, resp, agents) = validate(
            positions, velocities, radii, max_speeds, pref_velocities, time_step,
            time_horizon, neighbor_dist, max_neighbors, responsibilities, agents)
    else:
        pos = np.asarray(positions, dtype=np.float64)
        vel = np.asarray(velocities, dtype=np.float64)
        pref = np.asarray(pref_velocities, dtype=np.float64)
        rad = np.asarray(radii, dtype=np.float64)
        vmax = np.asarray(max_speeds, dtype=np.float64)
        dt, ndist, k_max = float(time_step), float(neighbor_dist), int(max_neighbors)
        tau = time_horizon
        if type(tau) is not float:
            tau = np.asarray(tau, dtype=np.float64)
            if tau.ndim == 0:
                tau = float(tau)
        resp = None if responsibilities is None else np.asarray(responsibilities, np.float64)
        if agents is not None and type(agents) is not tuple:
            agents = (int(agents),) if isinstance(agents, numbers.Integral) else tuple(
                int(a) for a in agents)
    with np.errstate(all="ignore"):
        return _step(pos, vel, rad, vmax, pref, dt, tau, ndist, k_max, resp, agents)


def _step(pos, vel, rad, vmax, pref, dt, tau, ndist, k_max, resp, agents):
    b, n = pos.shape[0], pos.shape[1]
    c = _consts(b, n, agents)
    sel, m, lanes = c.sel, c.m, c.lanes
    k = min(k_max, n - 1)
    p_a = pos[:, sel]  # (B, m, 2)
    opt = pref[:, sel].reshape(lanes, 2).T  # (2, L)
    r_max = _lanes(vmax, sel, b, m)
    r_sq = r_max * r_max

    # LP2's start: the preferred velocity, clipped to the speed disc.
    oo = opt * opt
    opt_sq = oo[0] + oo[1]
    big = opt_sq > r_sq
    if np.count_nonzero(big):
        result = np.where(big, opt / np.sqrt(opt_sq) * r_max, opt)
    else:
        result = opt

    if k > 0 and lanes > 0:
        # Pairs (other j, lane l), lane-last: rel_p[:, j, l] = p_j - p_a(l).
        rel_p = np.empty((2, n, b, m))  # C order, so that the reshape is a view
        np.subtract(pos.transpose(2, 1, 0)[..., None], p_a.transpose(2, 0, 1)[:, None],
                    out=rel_p)
        rel_p = rel_p.reshape(2, n, lanes)
        sq = rel_p * rel_p
        dist_sq = sq[0] + sq[1]
        valid = dist_sq < ndist * ndist
        valid &= c.notself
        n_valid = np.count_nonzero(valid)
        if n_valid:
            lines, slot_ok = _orca_lines(rel_p, dist_sq, valid, n_valid, vel, rad, dt, tau,
                                         resp, c, b, n, k)
            result = _linear_programs(lines, slot_ok, result, opt, r_max, r_sq, k)

    new_vel = np.ascontiguousarray(result.T).reshape(b, m, 2)
    new_pos = new_vel * dt
    new_pos += p_a
    return new_vel, new_pos


def _orca_lines(rel_p, dist_sq, valid, n_valid, vel, rad, dt, tau, resp, c, b, n, k):
    """ORCA lines of every (other, lane) pair, in neighbour order: (4, K, L) and (K, L)."""
    sel, m, lanes = c.sel, c.m, c.lanes
    v_a = vel[:, sel]
    rel_v = np.empty((2, n, b, m))
    np.subtract(v_a.transpose(2, 0, 1)[:, None], vel.transpose(2, 1, 0)[..., None], out=rel_v)
    rel_v = rel_v.reshape(2, n, lanes)  # v_a(l) - v_j
    comb_r, comb_sq = _combined_radii(rad, c, b, n)
    no_coll = dist_sq > comb_sq
    inv_dt = 1.0 / dt
    inv_tau = 1.0 / tau if type(tau) is float else 1.0 / _lanes(tau, sel, b, m)
    # The cut-off circle: of time_horizon without collision, of time_step in collision.
    colliding = np.count_nonzero(np.greater(valid, no_coll))
    inv = np.where(no_coll, inv_tau, inv_dt) if colliding else inv_tau
    w = rel_v - inv * rel_p
    ww = w * w
    w_len_sq = ww[0] + ww[1]
    wp = w * rel_p
    dot1 = wp[0] + wp[1]
    cutoff = dot1 < 0.0
    cutoff &= dot1 * dot1 > comb_sq * w_len_sq
    # Projection on the cut-off circle (or collision):
    circle = np.less_equal(no_coll, cutoff) if colliding else cutoff
    n_circle = np.count_nonzero(circle & valid)

    lines_all = np.empty((4, n, lanes))
    d_all = lines_all[2:]
    if n_circle:
        w_len = np.sqrt(w_len_sq)
        unit = w / w_len
        if colliding:  # coincident agents with equal velocities: w = 0 (RVO2: NaN)
            unit = np.where(w_len > 0.0, unit, c.tie_unit)
        u_circle = comb_r * inv
        u_circle -= w_len
        u_circle = u_circle * unit
    if n_circle < n_valid:  # some pairs project on a leg
        leg = np.sqrt(dist_sq - comb_sq)
        cross = rel_p * w[::-1]
        sgn = np.where(cross[0] > cross[1], 1.0, -1.0)  # left leg if rel_px*wy - rel_py*wx > 0
        a = rel_p * leg
        a *= sgn
        num = (rel_p * comb_r)[::-1]
        num *= _LEG_SIGN
        num += a  # left: (px*leg - py*r, px*r + py*leg); right: (-(px*leg + py*r), px*r - py*leg)
        d_leg = np.divide(num, dist_sq, out=d_all)
        vd = rel_v * d_leg
        dot2 = vd[0] + vd[1]
        u = dot2 * d_leg
        u -= rel_v
        if n_circle:
            np.copyto(d_all, unit[::-1] * _FLIP, where=circle)
            np.copyto(u, u_circle, where=circle)
    else:
        np.multiply(unit[::-1], _FLIP, out=d_all)
        u = u_circle
    if resp is None:
        u *= 0.5
    else:
        u *= _lanes(resp, sel, b, m)
    np.add(v_a.reshape(lanes, 2).T[:, None], u, out=lines_all[:2])

    # Neighbour order: nearest first, ties by lower index (stable sort), at most K.
    order = np.where(valid, dist_sq, _INF).argsort(axis=0, kind="stable")[:k]
    order *= lanes
    order += c.lane_index
    lines = lines_all.reshape(4, n * lanes).take(order, axis=1)  # (4, K, L)
    slot_ok = valid.reshape(-1).take(order)  # (K, L): a prefix of True per lane
    return lines, slot_ok


def _linear_programs(lines, slot_ok, result, opt, r_max, r_sq, k):
    """RVO2's LP2 over ``lines (4, K, L)`` (valid where ``slot_ok``), LP3 where infeasible.

    ``result`` is LP2's start (the preferred velocity ``opt`` clipped to the disc ``r_max``).
    In non-direction mode LP1 on line s does not depend on the running result, so each slot's
    LP1 is computed for all lanes at once, and only if some lane violates that slot.
    """
    lp, ld = lines[:2], lines[2:]
    pr = lp - result[:, None]
    prod = ld * pr[::-1]
    violated = prod[0] > prod[1]  # dx * (py - ry) - dy * (px - rx) > 0
    violated &= slot_ok
    if not np.count_nonzero(violated):
        return result  # the clipped preferred velocity is feasible everywhere

    # LP1, the part that does not depend on the other lines: for every slot.
    pd = lp * ld
    dot = pd[0] + pd[1]
    pp = lp * lp
    disc = dot * dot
    disc += r_sq
    disc -= pp[0] + pp[1]  # dot * dot + radius * radius - (px * px + py * py)
    sqrt_disc = np.sqrt(disc)
    neg_dot = -dot
    t_left0 = neg_dot - sqrt_disc
    t_right0 = neg_dot + sqrt_disc
    fail0 = disc < 0.0

    alive = None  # lanes whose LP2 has not failed (None: all)
    begin = None
    for s in range(k):
        if s == 0:
            v = violated[0]
        else:
            pr = lp[:, s] - result
            prod = ld[:, s] * pr[::-1]
            v = prod[0] > prod[1]
            v &= slot_ok[s]
            if alive is not None:
                v &= alive
        if not np.count_nonzero(v):
            continue
        p_s, d_s = lp[:, s], ld[:, s]
        if s:
            t_left, t_right, fail = _bounds(p_s[:, None], d_s[:, None], lp[:, :s], ld[:, :s],
                                            t_left0[s], t_right0[s], fail0[s], None, 0)
        else:
            t_left, t_right, fail = t_left0[0], t_right0[0], fail0[0]
        od = opt - p_s
        od *= d_s
        t = od[0] + od[1]  # dx * (opt_x - px) + dy * (opt_y - py)
        # Clamp to [t_left, t_right]; maximum/minimum return their 2nd argument on ties (as
        # the scalar code keeps t), and t_left <= t_right wherever the result is used.
        t = np.minimum(t_right, np.maximum(t_left, t))
        point = d_s * t
        point += p_s
        result = np.where(v > fail, point, result)
        newly = v & fail
        if np.count_nonzero(newly):
            if alive is None:
                alive = np.logical_not(newly)
                begin = np.full(newly.shape, k, dtype=np.intp)
                first = s
            else:
                alive &= ~newly
            begin[newly] = s

    if alive is not None:
        result = _lp3(lines, slot_ok, result, alive, begin, first, r_max, k)
    return result


def _bounds(ps, ds, pj, dj, t_left, t_right, fail, mask, axis):
    """RVO2's LP1 loop over the earlier lines j, as a reduction over ``axis``.

    Line s (``ps``, ``ds``) is cut by lines j (``pj``, ``dj``; only where ``mask``, None: all);
    the sequential ``t_left = max(..)``, ``t_right = min(..)`` with early exit when
    ``t_left > t_right`` equals the reduction, since both bounds are monotone.
    """
    dd = ds * dj[::-1]
    den = dd[0] - dd[1]  # dx * ey - dy * ex
    pdiff = ps - pj
    pdiff = dj * pdiff[::-1]
    num = pdiff[0] - pdiff[1]  # ex * (py - qy) - ey * (px - qx)
    parallel = np.abs(den) <= RVO2_EPSILON
    t = num / den
    ge = den >= 0.0  # line j bounds line s on the right (else on the left)
    if mask is not None:
        parallel &= mask
    if np.count_nonzero(parallel):
        bad = num < 0.0
        bad &= parallel  # parallel and on the wrong side: infeasible
        fail = fail | (bad[0] if den.shape[axis] == 1 and axis == 0
                       else np.logical_or.reduce(bad, axis=axis))
        skip = parallel if mask is None else np.logical_not(mask) | parallel
        right = np.greater(ge, skip)
        left = ge | skip
    elif mask is None:
        right = ge
        left = ge
    else:
        right = ge & mask
        left = np.logical_not(mask) | ge  # skip where not masked, or on the right
    t_r = np.where(right, t, _INF)
    t_l = np.where(left, -_INF, t)
    if den.shape[axis] == 1 and axis == 0:
        t_r, t_l = t_r[0], t_l[0]
    else:
        t_r = np.minimum.reduce(t_r, axis=axis)
        t_l = np.maximum.reduce(t_l, axis=axis)
    t_right = np.minimum(t_r, t_right)  # on ties keep the running bound, as min(a, b)
    t_left = np.maximum(t_l, t_left)
    fail = fail | (t_left > t_right)
    return t_left, t_right, fail


def _lp3(lines, slot_ok, result, alive, begin, i0, r_max, k):
    """RVO2's linearProgram3 (no obstacle lines) on the lanes whose LP2 failed.

    ``begin``: the line at which each lane's LP2 failed; ``i0``: the smallest of them. For each
    line i, the projected lines (i, j < i), their direction-mode LP1 and the direction-mode
    LP2 do not depend on the running result: they are computed for all i at once.
    """
    idx = np.logical_not(alive).nonzero()[0]
    lf = lines.take(idx, axis=2)  # (4, K, F)
    radius = r_max.take(idx)
    # Lane f processes line i if it is a real line and i >= begin: (I, F).
    active = np.less_equal(begin.take(idx), np.arange(i0, k)[:, None])
    active &= slot_ok[i0:].take(idx, axis=1)
    q, e, present = _projected_lines(lf, i0, k)
    candidate, active_ok = _direction_lp2(lf[2:, i0:], q, e, present, radius, active)
    result = result.copy()
    result[:, idx] = _least_violation(lf, result.take(idx, axis=1), candidate, active,
                                      active_ok, i0)
    return result


def _projected_lines(lf, i0, k):
    """Line i's projections of the lines j < i: points and unit directions (2, I, J, F)."""
    n_j = k - 1
    pf, df = lf[:2], lf[2:]
    pi, di = pf[:, i0:, None], df[:, i0:, None]  # line i (2, I, 1, F)
    pj, dj = pf[:, None, :n_j], df[:, None, :n_j]  # line j (2, 1, J, F)
    # Present where j < i and not parallel in the same direction.
    dd = di * dj[::-1]
    det = dd[0] - dd[1]  # dix * djy - diy * djx
    parallel = np.abs(det) <= RVO2_EPSILON
    present = _tri(k)[i0:, :n_j]  # (I, J, 1)
    any_parallel = np.count_nonzero(parallel & present)
    if any_parallel:
        dd = di * dj
        skip = (dd[0] + dd[1]) > 0.0
        skip &= parallel
        present = np.greater(present, skip)  # (I, J, F)
    pdiff = pi - pj
    pdiff = dj * pdiff[::-1]
    s = (pdiff[0] - pdiff[1]) / det
    q = pi + s * di
    if any_parallel:
        q = np.where(parallel, 0.5 * (pi + pj), q)
    e = dj - di
    ee = e * e
    e /= np.sqrt(ee[0] + ee[1])
    return q, e, present


def _direction_lp2(di, q, e, present, radius, active):
    """Direction-mode LP1 and LP2 over the projected lines of every line i at once.

    Returns each i's candidate velocity (2, I, F) and where its LP2 did not fail (I, F).
    """
    n_j = q.shape[2]
    opt = di[::-1] * _OPT_FLIP  # (-diy, dix), (2, I, F)
    # LP1 on projected line j against the present projected lines kk < j.
    qe = q * e
    dot = qe[0] + qe[1]
    qq = q * q
    disc = dot * dot
    disc += radius * radius
    disc -= qq[0] + qq[1]
    sqrt_disc = np.sqrt(disc)
    neg_dot = -dot
    t_left = neg_dot - sqrt_disc
    t_right = neg_dot + sqrt_disc
    fail = disc < 0.0
    if n_j > 1:
        mask = present[:, None] & _tri(n_j)[None]  # (I, J, Kk, F): present[i, kk] & kk < j
        t_left, t_right, fail = _bounds(q[:, :, :, None], e[:, :, :, None], q[:, :, None],
                                        e[:, :, None], t_left, t_right, fail, mask, 2)
    oe = opt[:, :, None] * e
    t = np.where((oe[0] + oe[1]) > 0.0, t_right, t_left)
    point = e * t
    point += q
    ri = opt * radius
    ok = None  # LP2 of i has not failed (None: all)
    for j in range(n_j):
        pr = q[:, :, j] - ri
        prod = e[:, :, j] * pr[::-1]
        v = prod[0] > prod[1]
        v &= present[:, j]
        if ok is not None:
            v &= ok
        f_j = fail[:, j]
        ri = np.where(v > f_j, point[:, :, j], ri)
        v &= f_j  # a failure (floating-point error): RVO2 keeps the old result
        ok = np.logical_not(v) if ok is None else np.greater(ok, v)
    return ri, active if ok is None else active & ok


def _least_violation(lf, rf, candidate, active, active_ok, i0):
    """LP3's sequential pass: adopt line i's candidate where it violates line i the most."""
    pf, df = lf[:2], lf[2:]
    distance = 0.0
    n_i = candidate.shape[1]
    for ii in range(n_i):
        i = i0 + ii
        pr = pf[:, i] - rf
        prod = df[:, i] * pr[::-1]
        go = np.less(prod[0] - prod[1] <= distance, active[ii])  # active, not (v <= distance)
        rf = np.where(go & active_ok[ii], candidate[:, ii], rf)
        if ii + 1 < n_i:
            pr = pf[:, i] - rf
            prod = df[:, i] * pr[::-1]
            distance = np.where(go, prod[0] - prod[1], distance)
    return rf
