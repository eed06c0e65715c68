"""Irregular seas and their loads on a small twin-hull craft (Fossen 2021, Sec. 10.2).

- `SeaState`: a spectrum (`usv_mujoco.vessel.wave_spectra.wave_spectrum`'s kinds and
  parameters), a main direction of travel, cos-2s spreading and N components;
  `SeaState.realize` draws a `WaveField` from a seeded Generator.
- `WaveField`: the sum of N deep-water Airy waves (Fossen 2021, Sec. 10.2; Faltinsen 1990,
  Ch. 2): elevation, orbital velocity and acceleration anywhere, at any time, vectorised.
- `wave_loads`: 3-DOF loads on a twin hull (a `VesselParams` with `Pontoons`), first-order
  (wave-frequency) and second-order (mean and slowly varying drift); see its docstring for
  the model and its derivation. They compute in `usv_mujoco.vessel.weather`'s kernels, which
  the step runs.

Directions as the package's: world x east, y north, angles counter-clockwise from +x; a wave's
direction is where it travels.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import numpy as np

from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.wave_spectra import spreading_function, wave_spectrum
from usv_mujoco.vessel.weather import (
    WAVE,
    broadcast_call,
    depth_factor,
    fill_wave_rows,
    wave_hull_record,
    wave_load_many,
    wave_terms,
    wavenumber,
)

ENERGY_BAND = (0.001, 0.997)
"""Default frequency band of a realization: from where 0.1 % of the spectrum's energy lies below
to where 0.3 % lies above (so Hs loses under 0.2 %)."""
_FIELDS = ("omega", "amplitude", "direction", "phase")
"""`WaveField`'s arrays."""
_SEARCH_GRID = np.geomspace(1e-2, 1e2, 4000)
"""Frequencies (rad/s) on which `SeaState.band` looks for the energy band."""


@dataclasses.dataclass(frozen=True, eq=False)
class WaveField:
    """One realization of a sea: N long-crested component waves,

        eta(x, y, t) = sum_i a_i cos(theta_i),
        theta_i = omega_i t - k_i (x cos beta_i + y sin beta_i) + phi_i,   k_i = omega_i^2 / g

    (deep water; Fossen 2021, Sec. 10.2). Arrays of shape (N,)."""

    omega: np.ndarray
    """Frequencies omega_i (rad/s)."""
    amplitude: np.ndarray
    """Amplitudes a_i (m)."""
    direction: np.ndarray
    """Directions of travel beta_i (rad)."""
    phase: np.ndarray
    """Phases phi_i (rad)."""

    def __post_init__(self) -> None:
        arrays = [np.array(getattr(self, f), dtype=float).ravel() for f in _FIELDS]
        if len({a.size for a in arrays}) != 1 or not np.isfinite(np.concatenate(arrays)).all():
            raise ValueError("WaveField: omega, amplitude, direction and phase must be finite "
                             "arrays of one length")
        if (arrays[0] <= 0).any() or (arrays[1] < 0).any():
            raise ValueError("WaveField: omega must be > 0 rad/s and amplitude >= 0 m")
        for name, a in zip(_FIELDS, arrays, strict=True):
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @classmethod
    def _drawn(cls, omega: np.ndarray, amplitude: np.ndarray, direction: np.ndarray,
               phase: np.ndarray) -> WaveField:
        """A field of arrays valid by construction (`SeaState.realize`'s: new, finite, of one
        length, omega > 0, amplitude >= 0), made read-only but not checked and copied again
        (every episode start draws one; the checks would cost as much as the draw)."""
        field = object.__new__(cls)
        for name, a in zip(_FIELDS, (omega, amplitude, direction, phase), strict=True):
            a.flags.writeable = False
            object.__setattr__(field, name, a)
        return field

    @classmethod
    def regular(cls, amplitude: float, omega: float, direction: float = 0.0,
                phase: float = 0.0) -> WaveField:
        """One regular wave."""
        return cls(np.array([omega]), np.array([amplitude]), np.array([direction]),
                   np.array([phase]))

    @property
    def wavenumber(self) -> np.ndarray:
        """k_i = omega_i^2 / g (rad/m), deep water's dispersion relation."""
        return wavenumber(self.omega)

    def theta(self, x, y, t) -> np.ndarray:
        """Phases theta_i at points (x, y) (m) and times t (s), broadcast; shape (..., N)."""
        x, y, t = (np.asarray(a, float)[..., None] for a in (x, y, t))
        k = self.wavenumber
        return (self.omega * t - k * (x * np.cos(self.direction) + y * np.sin(self.direction))
                + self.phase)

    def elevation(self, x, y, t) -> np.ndarray:
        """Surface elevation eta (m) at (x, y, t), broadcast."""
        return np.sum(self.amplitude * np.cos(self.theta(x, y, t)), axis=-1)

    def depth_factor(self, draft: float) -> np.ndarray:
        """Mean of exp(k z) over -draft <= z <= 0: (1 - exp(-k T)) / (k T), 1 at T = 0."""
        return depth_factor(self.wavenumber, draft)

    def rows(self, draft: float) -> np.ndarray:
        """The components as `usv_mujoco.vessel.weather.WAVE` rows for a hull of ``draft``
        (m), for the kernels."""
        rows = np.empty(len(self.omega), WAVE)
        fill_wave_rows(rows, self.omega, self.amplitude, self.direction, self.phase,
                       float(draft))
        return rows

    def velocity(self, x, y, t, draft: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal orbital velocity (east, north) in m/s at (x, y, t), averaged over the
        top ``draft`` metres: sum_i omega_i a_i e^(k_i z) cos(theta_i) (cos, sin)(beta_i)."""
        speed = self.omega * self.amplitude * self.depth_factor(draft) * np.cos(
            self.theta(x, y, t))
        return (np.sum(speed * np.cos(self.direction), axis=-1),
                np.sum(speed * np.sin(self.direction), axis=-1))

    def acceleration(self, x, y, t, draft: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal orbital acceleration (east, north) in m/s^2 at (x, y, t), averaged over
        the top ``draft`` metres: -sum_i omega_i^2 a_i e^(k_i z) sin(theta_i) (cos, sin)."""
        accel = -self.omega**2 * self.amplitude * self.depth_factor(draft) * np.sin(
            self.theta(x, y, t))
        return (np.sum(accel * np.cos(self.direction), axis=-1),
                np.sum(accel * np.sin(self.direction), axis=-1))


@dataclasses.dataclass(frozen=True)
class SeaState:
    """A sea state: spectrum, main direction, spreading and number of components."""

    spectrum_type: int
    """MSS's spectrum number 1-8 (`usv_mujoco.vessel.wave_spectra.SPECTRUM_TYPES`)."""
    parameters: tuple[float, ...]
    """Its parameters, e.g. (Hs, T0) for 3 or (Hs, w0, gamma) for 7 (m, s, rad/s)."""
    direction: float = 0.0
    """Main direction of travel (rad, counter-clockwise from world +x, east)."""
    spreading: int = 1
    """Exponent s of the cos-2s spreading (MSS: 1); 0: long-crested waves."""
    components: int = 64
    """Number N of component waves (one direction each)."""
    band: tuple[float, float] | None = None
    """Frequency band (rad/s) the components share; None: `ENERGY_BAND` of the spectrum."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", tuple(
            float(p) for p in np.atleast_1d(np.asarray(self.parameters, float))))
        wave_spectrum(self.spectrum_type, self.parameters, [1.0])  # checks kind and values
        if not math.isfinite(float(self.direction)):
            raise ValueError(f"SeaState.direction must be finite (rad), got "
                             f"{self.direction!r}")
        for name, low in (("components", 1), ("spreading", 0)):
            n = getattr(self, name)
            if isinstance(n, bool) or not isinstance(n, int) or n < low:
                raise ValueError(f"SeaState.{name} must be an integer >= {low}, got {n!r}")
        if self.band is not None:
            low, high = (float(f) for f in self.band)
            if not (math.isfinite(high) and 0 < low < high):
                raise ValueError(f"SeaState.band must be (low, high) rad/s with 0 < low < "
                                 f"high, got {self.band!r}")

    def spectrum(self, w) -> np.ndarray:
        """S(w) (m^2 s) of this sea state's spectrum."""
        return wave_spectrum(self.spectrum_type, self.parameters, w)

    def frequency_band(self) -> tuple[float, float]:
        """`band`, or the one holding all but `ENERGY_BAND`'s tails of the spectrum (a calm
        sea, which has none, gets the search grid's ends)."""
        if self.band is not None:
            return float(self.band[0]), float(self.band[1])
        w = _SEARCH_GRID
        S = self.spectrum(w)
        energy = np.concatenate(([0.0], np.cumsum(0.5 * (S[1:] + S[:-1]) * np.diff(w))))
        if energy[-1] <= 0:
            return float(w[0]), float(w[-1])
        share = energy / energy[-1]
        return (float(np.interp(ENERGY_BAND[0], share, w)),
                float(np.interp(ENERGY_BAND[1], share, w)))

    def realize(self, rng: np.random.Generator | np.random.RandomState) -> WaveField:
        """A seeded realization.

        The band is cut into N equal intervals of width dw; interval i holds one frequency
        drawn uniformly within it (MSS's ``waveDirectionalSpectrum`` scheme), so the component
        frequencies share no common period and the record never repeats (equally spaced ones
        would repeat after 2 pi / dw). Amplitude a_i = sqrt(2 E_i), E_i the spectrum's energy
        in interval i (trapezoid rule on 16 sub-intervals): Fossen's (2021, Sec. 10.2) and
        MSS's sqrt(2 S(w_i) dw) with S averaged over the interval, so that the components'
        variance is the band's whatever the draw (a narrow peak sampled at one random point
        per interval would make Hs itself random). Each component travels at the main
        direction plus an angle drawn from the spreading function (`spreading_function`, by
        its inverse distribution), the single-summation model that keeps N components for a
        short-crested sea; phases are uniform in [0, 2 pi). Draws, in order: N frequency
        offsets, N directions, N phases.
        """
        return WaveField._drawn(*self._draw(rng))

    def _draw(self, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`realize`'s frequencies, amplitudes, directions and phases (one call for the 3 N
        uniform draws: the same numbers as three calls of N)."""
        low, dw, amplitudes = self._intervals
        n = self.components
        u = rng.random(3 * n)
        omega = low + (np.arange(n) + u[:n]) * dw
        spread = _spreading_angles(u[n:2 * n], self.spreading)
        phase = 2.0 * math.pi * u[2 * n:]
        return omega, amplitudes, self.direction + spread, phase

    @functools.cached_property
    def _intervals(self) -> tuple[float, float, np.ndarray]:
        """The band's low end and interval width dw (rad/s), and each interval's amplitude
        sqrt(2 E_i) (m), E_i the spectrum's energy in it by the trapezoid rule on 16
        sub-intervals: what every realization shares, computed once."""
        low, high = self.frequency_band()
        dw = (high - low) / self.components
        fine = low + dw / 16 * np.arange(16 * self.components + 1)
        S = self.spectrum(fine)
        trapezoids = 0.5 * (S[1:] + S[:-1]) * (dw / 16)
        amplitudes = np.sqrt(2.0 * trapezoids.reshape(self.components, 16).sum(axis=1))
        amplitudes.flags.writeable = False
        return low, dw, amplitudes


def _spreading_angles(u: np.ndarray, s: int) -> np.ndarray:
    """Angles whose distribution is M(mu) of `spreading_function` (0 for s = 0), from
    uniform draws ``u``, by interpolating its cumulative distribution."""
    if s == 0:
        return np.zeros_like(u)
    return np.interp(u, *_spreading_distribution(s))


@functools.cache
def _spreading_distribution(s: int) -> tuple[np.ndarray, np.ndarray]:
    """The cumulative distribution of `spreading_function` with exponent ``s`` on a grid of
    angles mu: (its values in [0, 1], mu)."""
    mu = np.linspace(-math.pi / 2, math.pi / 2, 2001)
    M = spreading_function(mu, s)
    cdf = np.concatenate(([0.0], np.cumsum(0.5 * (M[1:] + M[:-1]) * np.diff(mu))))
    return cdf / cdf[-1], mu


class WaveLoads(NamedTuple):
    """Body-frame wave loads (X, Y, N) in N, N, N m, each of shape (3, ...)."""

    first_order: np.ndarray
    """Wave-frequency loads: Froude-Krylov and diffraction inertia plus the damping's change
    with the orbital velocity."""
    drift: np.ndarray
    """Second-order loads: mean and slowly varying drift."""


def wave_loads(field: WaveField, params: VesselParams, pose, nu_r, t) -> WaveLoads:
    """Wave loads on the twin hull of ``params`` (its `Pontoons`) at ``pose`` = (x, y, psi)
    (m, m, rad) moving at ``nu_r`` = (u_r, v_r, r), its body velocity through the (current's)
    water, at time ``t`` (s); arrays broadcast. What the step adds every substep
    (`usv_mujoco.vessel.weather.wave_load`).

    The hull: two pontoon lines at y = +-y_p, each of the hull's length L, over which the
    floating hull's mass m = rho nabla and its added masses a_u, a_v are spread uniformly
    (the waterline the strips of the cross-flow drag run along). Means over them, < >.

    First order, from the long-wave (G. I. Taylor) approximation (Faltinsen 1990, Ch. 3;
    Morison et al. 1950): a section that is small against the wave length feels the
    undisturbed flow's pressure gradient, rho A a_w (Froude-Krylov), plus the force that
    accelerating water past it takes, A' a_w (diffraction, A' its added mass per length), with
    a_w the orbital acceleration averaged over the draft T (exp(kz) -> (1 - exp(-kT)) / (kT)):

        X = (m + a_u) <a_wx>,   Y = (m + a_v) <a_wy>,
        N = (m + a_v) <x a_wy> - (m + a_u) <y a_wx>.

    For one component of phase theta0 at the origin, travelling at (cb, sb) in the body frame,
    with p = k cb L / 2 and q = k sb y_p, the means are closed forms: <e^(i theta)> = sinc(p)
    cos(q) e^(i theta0), <x e^(i theta)> = -i (L / 2) j1(p) cos(q) e^(i theta0) and <y e^(i
    theta)> = -i y_p sinc(p) sin(q) e^(i theta0), j1(p) = (sin p - p cos p) / p^2; so a
    component short against the hull averages out. The viscous part: the hull's damping
    (`usv_mujoco.vessel.params`: linear, quadratic and the cross-flow strips) acts on the
    velocity through the local water, as it does for a current, taking the water's motion
    over the hull as rigid, (u_w, v_w, r_w) = (<u_w>, <v_w>, <x v_w> / <x^2>): the waves
    change the damping by D(nu_r - nu_w)(nu_r - nu_w) - D(nu_r) nu_r, and the cross-flow strip
    at x_i meets v_r + x_i r - (v_w + x_i r_w). A free floating hull in long waves thus moves
    with the water: (m + a) nu_dot = (m + a) a_w.

    Second order: `drift_loads`. Zero amplitudes give exactly zero loads.
    """
    out = _loads(field, params, pose, nu_r, t)
    return WaveLoads(out[:3], out[3:])


def drift_loads(field: WaveField, params: VesselParams, pose, t) -> np.ndarray:
    """Second-order (mean and slowly varying) drift loads (X, Y, N), shape (3, ...).

    Mean drift of one regular wave of amplitude a at angle beta_r to the bow: the waves that
    the hull reflects push it along their direction of travel. Faltinsen's (1990, Ch. 5)
    short-wave result, 1/2 rho g a^2 sin^2(angle of the waves to a wall) per unit length of
    exposed waterline along its normal, taken for the pontoons' bows (width 2 B_p, normal x)
    and the weather pontoon's side (length L, normal y), and scaled by R^2, the share of the
    energy a vertical barrier of the hull's draft T reflects (Ursell 1947, deep water: R =
    pi I1(kT) / sqrt(pi^2 I1(kT)^2 + K1(kT)^2), R -> 1 in short waves, ~ pi (kT)^2 / 2 in
    long ones), so that long waves, which pass a shallow hull, push little:

        F(a, beta_r) = 1/2 rho g a^2 R^2 (2 B_p cos(beta_r) |cos(beta_r)|,
                                          L sin(beta_r) |sin(beta_r)|, 0)

    (no mean yaw moment: the model's waterline is symmetric about midship). Slowly varying
    drift by Newman's (1974) approximation with the geometric mean of the components' drift
    coefficients, which sums in O(N): with A_i = a_i R_i exp(j theta_i) at the hull's origin
    and g_i the bracket above,

        F(t) = 1/2 rho g Re[(sum_i A_i g_i) conj(sum_i A_i)],

    the mean drift of each component plus the difference-frequency beating of every pair
    (the sum frequencies, which a hull this size follows, are left out as Newman does).
    """
    zero = np.zeros(())
    return _loads(field, params, pose, (zero, zero, zero), t)[3:]


def _loads(field: WaveField, params: VesselParams, pose, nu_r, t) -> np.ndarray:
    """`usv_mujoco.vessel.weather.wave_load` over the broadcast of the arguments, (6, ...)."""
    if params.pontoons is None:
        raise ValueError("wave loads need a vessel with pontoons: VesselParams.pontoons is "
                         "None")
    hull = wave_hull_record(params)
    terms = wave_terms(field.rows(params.draft), hull)
    x, y, psi = pose
    u_r, v_r, r = nu_r

    def kernel(h, columns, out):
        wave_load_many(h, terms, columns, out)

    return broadcast_call(kernel, 6, hull, t, x, y, psi, u_r, v_r, r)
