"""The wind and wave loads in compiled kernels: what every physics substep adds to the thrust.

One implementation, for the step (`usv_mujoco.vessel.coupling`) and for the analysis functions
of `usv_mujoco.vessel.wind` and `usv_mujoco.vessel.waves`, which call these kernels in loops:

- `blendermann`: Blendermann's (1994) coefficients and loads as MSS's ``blendermann94.m``
  (Fossen's frames); `wind_load`: from the relative wind in this package's frames.
- `wave_load`: the first-order (long-wave inertia and the damping of the water's motion) and
  second-order (Newman's mean and slowly varying drift) wave loads on a twin hull, summed over
  the components of a realization (the model and its derivation: `usv_mujoco.vessel.waves`),
  every substep, exactly as written there: no term is held over from an earlier substep or
  advanced incrementally. The components' numbers are arrays (`WAVE_TERMS`), not records, and
  the sums over them (`_wave_sums`: three cosines and sines per component, of the phase, of
  k cos(beta) L / 2 and of k sin(beta) y_p, by an exact reduction and series without a branch)
  and over the cross-flow strips run in the processor's vector units, the additions in the
  compiler's order: within 1e-14 of the sequential sums (8e-16 of the terms' magnitudes
  measured, `tests/test_waves.py`), so the loads are the same to round-off.
- `Weather`: what a model's vessels carry of the wind and the sea, one realization each (the
  records `WINDAGE`, `WAVE_HULL`, `GUST` and the components' `WAVE_TERMS`, made of `WAVE`
  records), and their clocks; `weather_loads` sums the loads on one vessel.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, vectorize

from usv_mujoco.vessel.exposure import AIR_DENSITY_KG_M3, Windage
from usv_mujoco.vessel.native import kernel_record
from usv_mujoco.vessel.params import GRAVITY_M_S2, VesselParams
from usv_mujoco.vessel.special import (
    bessel_i1e,
    bessel_k1e,
    cos_and_sin,
    cos_reduced,
    sinc_and_j1,
)
from usv_mujoco.vessel.wave_spectra import GRAVITY_M_S2 as MSS_GRAVITY_M_S2

WINDAGE = np.dtype([
    ("frontal_area", "f8"), ("lateral_area", "f8"), ("centroid_height", "f8"),
    ("centroid_forward", "f8"), ("length_overall", "f8"), ("CDt", "f8"), ("CDl_bow", "f8"),
    ("CDl_stern", "f8"), ("delta", "f8"), ("kappa", "f8"), ("air_density", "f8"),
])
"""A hull's windage for the kernels: `usv_mujoco.vessel.exposure.Windage` and its Blendermann
coefficients (m^2, m, -), and the density of air (kg/m^3)."""

WAVE_HULL = np.dtype([
    ("half_length", "f8"), ("pontoon_offset", "f8"), ("bow_width", "f8"),
    ("inertia_surge", "f8"), ("inertia_sway", "f8"), ("drift_scale", "f8"),
    ("d_u", "f8"), ("d_v", "f8"), ("d_r", "f8"), ("q_u", "f8"), ("q_v", "f8"), ("q_r", "f8"),
    ("strips", "i8"), ("strip_first", "f8"), ("strip_step", "f8"), ("crossflow_gain", "f8"),
])
"""A twin hull for the wave kernels: L / 2 (m), the pontoons' offset y_p (m), the two bows'
width 2 B_p (m), m + a_u and m + a_v (kg), 1/2 rho g (N/m^3), and the hull's damping (as
`usv_mujoco.vessel.hydrodynamics.HULL`'s fields of the same names)."""

GUST = np.dtype([("omega", "f8"), ("amplitude", "f8"), ("phase", "f8")])
"""One gust harmonic: 2 pi f (rad/s), amplitude (m/s), phase (rad)."""

WAVE = np.dtype([
    ("omega", "f8"), ("k", "f8"), ("velocity", "f8"), ("acceleration", "f8"), ("drift", "f8"),
    ("cos", "f8"), ("sin", "f8"), ("phase", "f8"),
])
"""One component wave for the kernels: omega (rad/s), k = omega^2 / g (rad/m), the draft-
averaged orbital velocity and acceleration amplitudes omega a D and omega^2 a D (m/s, m/s^2,
D = (1 - exp(-k T)) / (k T)), the reflected amplitude a R(k T) (m, Ursell's R), the cosine
and sine of its direction of travel, and its phase (rad)."""


@vectorize(["float64(float64)"], cache=True)
def reflection_coefficient(kd):
    """Ursell's (1947) reflection coefficient R(k d) of a thin fixed vertical barrier reaching
    depth d below the surface in deep water: R = 1 / sqrt(1 + (K1(kd) / (pi I1(kd)))^2); a
    ufunc."""
    kd = min(kd, 50.0)  # R = 1 to double precision beyond
    ratio = bessel_k1e(kd) * math.exp(-2.0 * kd) / (math.pi * bessel_i1e(kd))
    return 1.0 / math.sqrt(1.0 + ratio * ratio)


@vectorize(["float64(float64)"], cache=True)
def wavenumber(omega):
    """Deep water's wave number k = omega^2 / g (rad/m) of a frequency omega (rad/s), with
    MSS's g; a ufunc."""
    return omega * omega / MSS_GRAVITY_M_S2


@vectorize(["float64(float64, float64)"], cache=True)
def depth_factor(k, draft):
    """Mean of exp(k z) over -draft <= z <= 0 (k rad/m, draft m): (1 - exp(-k T)) / (k T), 1
    at T = 0; a ufunc."""
    if draft == 0.0:
        return 1.0
    kt = k * draft
    return -math.expm1(-kt) / kt


@njit(cache=True)
def fill_wave_rows(rows, omega, amplitude, direction, phase, draft: float) -> None:
    """``rows`` (N,) `WAVE` of the components (omega, amplitude, direction, phase) (N,) each
    (rad/s, m, rad, rad) for a hull of ``draft`` (m)."""
    for j in range(rows.shape[0]):
        w, a = omega[j], amplitude[j]
        k = wavenumber(w)
        depth = depth_factor(k, draft)
        row = rows[j]
        row.omega, row.k, row.phase = w, k, phase[j]
        row.velocity = w * a * depth
        row.acceleration = w * w * a * depth
        row.drift = a * reflection_coefficient(k * draft)
        row.cos, row.sin = math.cos(direction[j]), math.sin(direction[j])


@njit(cache=True)
def blendermann(w, gamma: float, speed: float):
    """(CX, CY, CK, CN, X, Y, N) of ``w`` (a `WINDAGE` record) at relative angle ``gamma``
    (rad) and speed ``speed`` (m/s), MSS ``blendermann94.m``'s formulas (Fossen's frames;
    `usv_mujoco.vessel.wind.blendermann94` writes them out)."""
    afw, alw, loa = w.frontal_area, w.lateral_area, w.length_overall
    hm = alw / loa
    cdlaf = w.CDl_bow if abs(gamma) <= math.pi / 2 else w.CDl_stern
    cdl = cdlaf * afw / alw
    den = 1 - 0.5 * w.delta * (1 - cdl / w.CDt) * math.sin(2 * gamma) ** 2
    cx = -cdlaf * math.cos(gamma) / den
    cy = w.CDt * math.sin(gamma) / den
    ck = w.kappa * (w.centroid_height / hm) * cy
    cn = (w.centroid_forward / loa - 0.18 * (gamma - math.pi / 2)) * cy
    rho_a = w.air_density
    x = 0.5 * cx * rho_a * speed**2 * afw
    y = 0.5 * cy * rho_a * speed**2 * alw
    n = 0.5 * cn * rho_a * speed**2 * alw * loa
    return cx, cy, ck, cn, x, y, n


@njit(cache=True)
def wind_load(w, east: float, north: float, c: float, s: float, u: float, v: float):
    """Wind force and moment (X, Y, N) on a hull at heading psi (c, s = cos, sin psi) moving at
    body velocity (u, v) over ground, from the wind (east, north) over ground (m/s), in this
    package's body frame (y to port); a wind from starboard is the mirror image of one from
    port (`usv_mujoco.vessel.wind.wind_loads`)."""
    u_rw = u - (c * east + s * north)
    v_rw = v - (c * north - s * east)
    gamma = math.atan2(v_rw, u_rw)
    _, _, _, _, x, y, n = blendermann(w, abs(gamma), math.hypot(u_rw, v_rw))
    side = 1.0 if gamma < 0 else -1.0
    return x, side * y, side * n


@njit(cache=True)
def gust_speed(gusts, row: int, t: float) -> float:
    """Sum of the gust harmonics ``gusts[row]`` (`GUST` records) at time ``t`` (s), m/s."""
    total = 0.0
    for j in range(gusts.shape[1]):
        g = gusts[row, j]
        total += g.amplitude * cos_reduced(g.omega * t + g.phase)
    return total


@njit(cache=True)
def _damping_change(linear: float, quadratic: float, velocity: float, water: float) -> float:
    """-(d + q |s - w|)(s - w) + (d + q |s|) s: the damping's change when the water moves at
    ``water`` under a body moving at ``velocity`` through still water; 0 for ``water`` = 0."""
    relative = velocity - water
    return (-(linear + quadratic * abs(relative)) * relative
            + (linear + quadratic * abs(velocity)) * velocity)


WAVE_TERMS = ("omega", "phase", "k_east", "k_north", "cos", "sin", "k_half_length",
              "k_pontoon_offset", "velocity", "acceleration", "drift")
"""What the wave kernel reads of each component, a row each of one (len(WAVE_TERMS), N) array
per vessel (arrays of numbers, not of records, so that the processor's vector units take
several components at once): a `WAVE` record's omega, phase, cos, sin, velocity, acceleration
and drift, its wave number along east and north, k cos beta and k sin beta (rad/m), and k L / 2
and k y_p (rad) of the hull."""
(_OMEGA, _PHASE, _K_EAST, _K_NORTH, _TRAVEL_COS, _TRAVEL_SIN, _K_HALF, _K_OFFSET, _VELOCITY,
 _ACCELERATION, _DRIFT) = range(len(WAVE_TERMS))


@njit(cache=True)
def fill_wave_terms(terms, waves, h) -> None:
    """``terms`` (len(`WAVE_TERMS`), N) of the component waves ``waves`` (N,) (`WAVE`
    records) on the twin hull ``h`` (a `WAVE_HULL` record)."""
    for j in range(waves.shape[0]):
        w = waves[j]
        terms[_OMEGA, j], terms[_PHASE, j] = w.omega, w.phase
        terms[_K_EAST, j], terms[_K_NORTH, j] = w.k * w.cos, w.k * w.sin
        terms[_TRAVEL_COS, j], terms[_TRAVEL_SIN, j] = w.cos, w.sin
        terms[_K_HALF, j], terms[_K_OFFSET, j] = w.k * h.half_length, w.k * h.pontoon_offset
        terms[_VELOCITY, j], terms[_ACCELERATION, j] = w.velocity, w.acceleration
        terms[_DRIFT, j] = w.drift


def wave_terms(waves: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """The (1, len(`WAVE_TERMS`), N) terms of the component waves ``waves`` (N,) `WAVE` on the
    hull of the (1,) `WAVE_HULL` record ``hull``: what `wave_load` takes as ``terms``."""
    terms = np.empty((1, len(WAVE_TERMS), len(waves)))
    fill_wave_terms(terms[0], np.ascontiguousarray(waves, WAVE), hull[0])
    return terms


@njit(cache=True, fastmath={"reassoc"}, error_model="numpy")
def _wave_sums(h, terms, row: int, t: float, position: tuple[float, float],
               heading: tuple[float, float]):
    """`wave_load`'s sums over the components ``terms[row]`` at ``position`` and ``heading``
    at time ``t``: the water's velocity means <u>, <v>, <x v>, its acceleration means <a_x>,
    <a_y>, <x a_y>, <y a_x>, and Newman's Re, Im of sum A_i, sum g_x A_i and sum g_y A_i.

    The loop runs in the processor's vector units, several components at a time: it has no
    branch (`cos_and_sin`, `sinc_and_j1`), and ``reassoc`` lets the compiler
    reorder its arithmetic, which it does to collect the sums in the vector lanes. The result
    is the sequential sums' to round-off (within 1e-14 of the terms' magnitudes, 8e-16
    measured, `tests/test_waves.py`; the reduction of the phases stays exact, to 3e6 rad
    measured), the same bits for the same numbers on a given machine."""
    (x, y), (c, s) = position, heading
    half, y_p, bow = h.half_length, h.pontoon_offset, h.bow_width
    u_w = v_w = xv_w = 0.0  # velocity means <u>, <v>, <x v>
    a_x = a_y = xa_y = ya_x = 0.0  # acceleration means <a_x>, <a_y>, <x a_y>, <y a_x>
    total_re = total_im = gx_re = gx_im = gy_re = gy_im = 0.0
    for j in range(terms.shape[2]):
        theta = (terms[row, _OMEGA, j] * t + terms[row, _PHASE, j]
                 - (terms[row, _K_EAST, j] * x + terms[row, _K_NORTH, j] * y))
        cb = terms[row, _TRAVEL_COS, j] * c + terms[row, _TRAVEL_SIN, j] * s
        sb = terms[row, _TRAVEL_SIN, j] * c - terms[row, _TRAVEL_COS, j] * s
        p = terms[row, _K_HALF, j] * cb
        ct, st = cos_and_sin(theta)
        cp, sp = cos_and_sin(p)
        cq, sq = cos_and_sin(terms[row, _K_OFFSET, j] * sb)
        sinc, j1 = sinc_and_j1(p, cp, sp)
        velocity, acceleration = terms[row, _VELOCITY, j], terms[row, _ACCELERATION, j]
        mean_cos, mean_sin = sinc * cq * ct, sinc * cq * st
        x_cos, x_sin = half * j1 * cq * st, -half * j1 * cq * ct
        y_sin = -y_p * sinc * sq * ct
        u_w += velocity * cb * mean_cos
        v_w += velocity * sb * mean_cos
        xv_w += velocity * sb * x_cos
        a_x -= acceleration * cb * mean_sin
        a_y -= acceleration * sb * mean_sin
        xa_y -= acceleration * sb * x_sin
        ya_x -= acceleration * cb * y_sin
        re, im = terms[row, _DRIFT, j] * ct, terms[row, _DRIFT, j] * st
        gx, gy = bow * cb * abs(cb), 2.0 * half * sb * abs(sb)
        total_re += re
        total_im += im
        gx_re += gx * re
        gx_im += gx * im
        gy_re += gy * re
        gy_im += gy * im
    return (u_w, v_w, xv_w, a_x, a_y, xa_y, ya_x, total_re, total_im, gx_re, gx_im, gy_re,
            gy_im)


@njit(cache=True, fastmath={"reassoc"})
def _crossflow_change(h, v_r: float, r: float, v_w: float, r_w: float) -> tuple[float, float]:
    """The change of the cross-flow strips' sums (sum of -s|s|, of -x s|s|) of hull ``h`` at
    v_r + x r (m/s) when the water under them moves at v_w + x r_w: 0 for v_w = r_w = 0
    (every strip's change is). Summed in any order (``reassoc``), in the vector units."""
    cf_y = cf_n = 0.0
    for i in range(h.strips + 1):
        xi = h.strip_first + i * h.strip_step
        calm = v_r + xi * r
        wave = calm - (v_w + xi * r_w)
        change = wave * abs(wave) - calm * abs(calm)
        cf_y -= change
        cf_n -= xi * change
    return cf_y, cf_n


@njit(cache=True)
def wave_load(h, terms, row: int, t: float, position: tuple[float, float],
              heading: tuple[float, float], nu_r: tuple[float, float, float]):
    """Wave loads on a twin hull ``h`` (a `WAVE_HULL` record) at ``position`` (x, y) (m) with
    heading psi (``heading``: cos psi, sin psi) moving at ``nu_r`` (u_r, v_r, r) through the
    (current's) water at time ``t`` (s), summed over the component waves ``terms[row]``
    (`WAVE_TERMS` rows): (X1, Y1, N1, X2, Y2, N2), first order and drift (N, N, N m), in the
    body frame.

    Per component, with theta0 its phase at the origin, (cb, sb) its direction of travel in
    the body frame and p = k cb L / 2, q = k sb y_p, the means over the two pontoon lines
    (y = +-y_p, -L/2 <= x <= L/2) are <cos theta> = sinc(p) cos(q) cos(theta0), <x sin theta>
    = -(L / 2) j1(p) cos(q) cos(theta0), <y sin theta> = -y_p sinc(p) sin(q) cos(theta0) and
    their like, which give the inertia loads and the water's rigid-body motion (u_w, v_w, r_w)
    that the damping acts on (`usv_mujoco.vessel.waves`). The sums over the components and
    over the cross-flow strips run in the processor's vector units (`_wave_sums`,
    `_crossflow_change`)."""
    u_r, v_r, r = nu_r
    (u_w, v_w, xv_w, a_x, a_y, xa_y, ya_x, total_re, total_im, gx_re, gx_im, gy_re,
     gy_im) = _wave_sums(h, terms, row, t, position, heading)
    half = h.half_length
    r_w = xv_w / (half * half / 3.0)  # <x v> / <x^2>, <x^2> = L^2 / 12
    x1 = h.inertia_surge * a_x + _damping_change(h.d_u, h.q_u, u_r, u_w)
    y1 = h.inertia_sway * a_y + _damping_change(h.d_v, h.q_v, v_r, v_w)
    n1 = (h.inertia_sway * xa_y - h.inertia_surge * ya_x
          + _damping_change(h.d_r, h.q_r, r, r_w))
    cf_y, cf_n = _crossflow_change(h, v_r, r, v_w, r_w)
    y1 += h.crossflow_gain * cf_y
    n1 += h.crossflow_gain * cf_n
    x2 = h.drift_scale * (gx_re * total_re + gx_im * total_im)
    y2 = h.drift_scale * (gy_re * total_re + gy_im * total_im)
    return x1, y1, n1, x2, y2, 0.0


@njit(cache=True)
def blendermann_many(w, columns, out) -> None:
    """`blendermann` at each of the angles and speeds ``columns`` (2, n) into ``out`` (7, n)."""
    for j in range(columns.shape[1]):
        values = blendermann(w, columns[0, j], columns[1, j])
        for k in range(7):
            out[k, j] = values[k]


@njit(cache=True)
def wind_load_many(w, columns, out) -> None:
    """`wind_load` at each of the (east, north, psi, u, v) ``columns`` (5, n) into ``out``
    (3, n)."""
    for j in range(columns.shape[1]):
        east, north, psi, u, v = (columns[0, j], columns[1, j], columns[2, j], columns[3, j],
                                  columns[4, j])
        values = wind_load(w, east, north, math.cos(psi), math.sin(psi), u, v)
        for k in range(3):
            out[k, j] = values[k]


@njit(cache=True)
def wave_load_many(h, terms, columns, out) -> None:
    """`wave_load` of the waves ``terms`` (1, len(`WAVE_TERMS`), N) at each of the (t, x, y,
    psi, u_r, v_r, r) ``columns`` (7, n) into ``out`` (6, n)."""
    for j in range(columns.shape[1]):
        c = columns[:, j]
        values = wave_load(h, terms, 0, c[0], (c[1], c[2]), (math.cos(c[3]), math.sin(c[3])),
                           (c[4], c[5], c[6]))
        for k in range(6):
            out[k, j] = values[k]


def broadcast_call(kernel, rows: int, record, *args) -> np.ndarray:
    """``kernel(record[0], columns, out)`` over the broadcast of ``args`` (arrays or numbers)
    stacked as ``columns`` (len(args), n), ``record`` a (1,) kernel record: the (rows,
    *shape) results; the analysis functions' way into the kernels."""
    arrays = np.broadcast_arrays(*(np.asarray(a, float) for a in args))
    shape = arrays[0].shape
    columns = np.ascontiguousarray(np.stack([a.ravel() for a in arrays]))
    out = np.empty((rows, columns.shape[1]))
    kernel(record[0], columns, out)
    return out.reshape((rows, *shape))


class Weather(NamedTuple):
    """The wind and the sea over a model's E vessels, for the kernels: one realization each."""

    windage: np.ndarray
    """The vessels' (1,) `WINDAGE` record."""
    hull: np.ndarray
    """Their (1,) `WAVE_HULL` record."""
    winds: np.ndarray
    """Each vessel's mean wind over ground (east, north) (E, 2), m/s."""
    gusts: np.ndarray
    """Each one's gust harmonics (E, G) `GUST`, along its mean wind."""
    wave_terms: np.ndarray
    """Each one's component waves (E, len(`WAVE_TERMS`), N)."""
    steps: np.ndarray
    """Substeps each vessel has run since its realization started (E,): its clock."""
    blowing: bool
    """Whether any vessel feels wind or waves (False: the forcing adds nothing, not even 0)."""


@njit(cache=True, inline="always")
def weather_loads(weather, i: int, dt: float, position: tuple[float, float],
                  heading: tuple[float, float], nu: tuple[float, float, float],
                  current: tuple[float, float]):
    """Wind and wave loads (X, Y, N) on vessel ``i`` of ``weather`` in the middle of its next
    substep of ``dt`` seconds: at ``position`` (x, y) (m) with heading psi (``heading``: cos
    psi, sin psi, which the step has at hand) moving at ``nu`` (u, v, r) over ground in the
    ``current`` (u_c, v_c) (body frame, m/s)."""
    c, s = heading
    u, v, r = nu
    t = (weather.steps[i] + 0.5) * dt
    fx = fy = fn = 0.0
    east, north = weather.winds[i, 0], weather.winds[i, 1]
    if weather.gusts.shape[1] > 0:
        mean = math.hypot(east, north)
        if mean > 0.0:
            scale = (mean + gust_speed(weather.gusts, i, t)) / mean
            east, north = scale * east, scale * north
    if east != 0.0 or north != 0.0:
        fx, fy, fn = wind_load(weather.windage[0], east, north, c, s, u, v)
    if weather.wave_terms.shape[2] > 0:
        x1, y1, n1, x2, y2, n2 = wave_load(weather.hull[0], weather.wave_terms, i, t, position,
                                           heading, (u - current[0], v - current[1], r))
        fx += x1 + x2
        fy += y1 + y2
        fn += n1 + n2
    return fx, fy, fn


def windage_record(w: Windage | None) -> np.ndarray:
    """The (1,) `WINDAGE` record of windage ``w`` (unit values for None: a vessel without
    windage never meets wind, `WeatherArrays.set` refuses it)."""
    if w is None:
        return kernel_record(WINDAGE, **{name: 1.0 for name in WINDAGE.names})
    c = w.coefficients
    return kernel_record(
        WINDAGE, frontal_area=w.frontal_area, lateral_area=w.lateral_area,
        centroid_height=w.centroid_height, centroid_forward=w.centroid_forward,
        length_overall=w.length_overall, CDt=c.CDt, CDl_bow=c.CDl_bow, CDl_stern=c.CDl_stern,
        delta=c.delta, kappa=c.kappa, air_density=AIR_DENSITY_KG_M3)


def wave_hull_record(params: VesselParams) -> np.ndarray:
    """The (1,) `WAVE_HULL` record of ``params`` and its pontoons (a unit pontoon when it has
    none: such a vessel never meets waves, `Weather` refuses them for it)."""
    offset, beam = ((1.0, 1.0) if params.pontoons is None
                    else (params.pontoons.offset, params.pontoons.beam))
    (d_u, d_v, d_r), (q_u, q_v, q_r) = params.linear_damping, params.quadratic_damping
    return kernel_record(
        WAVE_HULL, half_length=0.5 * params.hull_length, pontoon_offset=offset,
        bow_width=2.0 * beam, inertia_surge=params.mass + params.added_mass[0],
        inertia_sway=params.mass + params.added_mass[1],
        drift_scale=0.5 * params.water_density * GRAVITY_M_S2,
        d_u=d_u, d_v=d_v, d_r=d_r, q_u=q_u, q_v=q_v, q_r=q_r,
        strips=params.crossflow_strips, strip_first=-0.5 * params.hull_length,
        strip_step=params.hull_length / params.crossflow_strips,
        crossflow_gain=params.crossflow_gain)


class WeatherArrays:
    """E vessels' weather, mutable: what `Weather` records are made of (made calm: no wind,
    no waves).

    Each vessel holds one wind (mean and gusts) and one sea (component waves); vessels with
    fewer components than the widest are padded with silent ones (zero amplitude, which add
    exactly zero). `set` starts a vessel's clock anew.
    """

    def __init__(self, params: VesselParams, envs: int) -> None:
        self.params = params
        self.windage = windage_record(params.windage)
        self.hull = wave_hull_record(params)
        self.winds = np.zeros((envs, 2))
        self.gusts = np.zeros((envs, 0), GUST)
        self.waves = np.zeros((envs, 0), WAVE)
        self.wave_terms = np.zeros((envs, len(WAVE_TERMS), 0))
        self.steps = np.zeros(envs, np.int64)

    def set(self, vessel: int, wind: tuple[float, float] = (0.0, 0.0),
            gusts: np.ndarray | None = None, waves: np.ndarray | None = None) -> None:
        """Vessel ``vessel``'s mean wind (east, north) (m/s), gust harmonics (`GUST` rows) and
        component waves (`WAVE` rows), from time 0; ValueError for wind on a vessel without
        windage or waves on one without pontoons."""
        gusts = np.zeros(0, GUST) if gusts is None else np.asarray(gusts, GUST)
        waves = np.zeros(0, WAVE) if waves is None else np.asarray(waves, WAVE)
        if self.params.windage is None and (wind[0] != 0.0 or wind[1] != 0.0
                                            or np.any(gusts["amplitude"] != 0.0)):
            raise ValueError("wind needs a vessel with windage: VesselParams.windage is None")
        if self.params.pontoons is None and (np.any(waves["drift"] != 0.0)
                                             or np.any(waves["velocity"] != 0.0)):
            raise ValueError("waves need a vessel with pontoons: VesselParams.pontoons is None")
        self.gusts = _widened(self.gusts, len(gusts))
        self.waves = _widened(self.waves, len(waves))
        self.wave_terms = _widened(self.wave_terms, len(waves))
        self.winds[vessel] = wind
        _fill(self.gusts[vessel], gusts)
        _fill(self.waves[vessel], waves)
        fill_wave_terms(self.wave_terms[vessel], self.waves[vessel], self.hull[0])
        self.steps[vessel] = 0

    def record(self) -> Weather:
        """The `Weather` the kernels take: views of these arrays (made anew after `set`)."""
        blowing = bool(np.any(self.winds != 0.0) or self.gusts.shape[1] or self.waves.shape[1])
        return Weather(self.windage, self.hull, self.winds, self.gusts, self.wave_terms,
                       self.steps, blowing)

    def copy(self) -> WeatherArrays:
        """A twin with copies of the arrays."""
        twin = WeatherArrays.__new__(WeatherArrays)
        twin.__dict__.update({name: value.copy() if isinstance(value, np.ndarray) else value
                              for name, value in self.__dict__.items()})
        return twin


def _fill(row: np.ndarray, records: np.ndarray) -> None:
    """``row`` (n,) set to ``records`` (at most n), then silent (zero) records."""
    row[:len(records)] = records
    if len(records) < len(row):
        row[len(records):] = np.zeros((), row.dtype)


def _widened(rows: np.ndarray, width: int) -> np.ndarray:
    """``rows`` (E, ..., n), padded with zeros to at least ``width`` along the last axis."""
    if rows.shape[-1] >= width:
        return rows
    wider = np.zeros((*rows.shape[:-1], width), rows.dtype)
    wider[..., :rows.shape[-1]] = rows
    return wider
