"""Wind loads and wind fields as Fossen (2021, Sec. 10.1) writes them.

- `blendermann94` is MSS's ``LIBRARY/environment/blendermann94.m`` (Fossen's Marine Systems
  Simulator) line for line: Blendermann's (1994) wind coefficients CX, CY, CK, CN of his 17
  vessel types and the loads tau_w = (X, Y, N), in Fossen's frames (body y to starboard, yaw
  clockwise seen from above, gamma_r the relative wind's angle of attack, 0 on the bow).
- `wind_loads` gives the loads on a hull's `usv_mujoco.vessel.exposure.Windage` (its
  projected areas, their centroid and its Blendermann coefficients; a `VesselParams` preset
  holds the Otter's, Froude-scaled for the paper's boat) in this package's frames (body y to
  port, yaw counter-clockwise) from the relative wind: wind over ground minus the vessel's
  velocity. Both compute in the kernels of `usv_mujoco.vessel.weather`, which the step runs.
- `WindField` is a mean wind plus seeded gusts from the NORSOK N-003 (Froya) spectrum,
  `norsok_wind_spectrum`; `WindField.realize` draws one realization, a `WindRealization`.

Directions are those of the package: world x east, y north, angles counter-clockwise from +x,
and a wind's direction is where its velocity points (where the air goes), as for the current.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import numpy as np

from usv_mujoco.vessel.exposure import (
    BlendermannCoefficients,
    Windage,
    blendermann_type,
    check_finite,
    check_non_negative,
    check_positive,
)
from usv_mujoco.vessel.weather import (
    GUST,
    blendermann_many,
    broadcast_call,
    wind_load_many,
    windage_record,
)


def _finite_array(name: str, value) -> np.ndarray:
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be numbers, got {value!r}") from err
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x



class BlendermannLoads(NamedTuple):
    """What `blendermann94` returns, in MSS's order: ``tau_w, CX, CY, CK, CN = ...``."""

    tau_w: np.ndarray
    """(X, Y, N) in N, N, N m: shape (3,) for a scalar angle, (3, n) for n angles."""
    CX: np.ndarray
    """Surge coefficient on the frontal area AFw (-), one per angle."""
    CY: np.ndarray
    """Sway coefficient on the lateral area ALw (-)."""
    CK: np.ndarray
    """Roll coefficient on ALw sH (-)."""
    CN: np.ndarray
    """Yaw coefficient on ALw Loa (-)."""


def blendermann94(gamma_r, V_r, AFw: float, ALw: float, sH: float, sL: float, Loa: float,
                  vessel_no: int | BlendermannCoefficients) -> BlendermannLoads:
    """Blendermann's (1994) wind coefficients and loads, as MSS's ``blendermann94.m``.

    ``gamma_r`` the relative wind's angle of attack (rad, 0 = wind on the bow; Blendermann's
    formulas are for 0..pi, negative angles are taken as MSS takes them), ``V_r`` its speed
    (m/s), ``AFw`` / ``ALw`` the frontal / lateral projected areas (m^2), ``sH`` the height of
    ALw's centroid above the waterline and ``sL`` its distance forward of the main section
    Loa / 2 (m; MSS's docstring swaps the two words, its formulas use them so), ``Loa`` the
    length overall (m), ``vessel_no`` 1-17 (`BLENDERMANN_TYPES`) or explicit coefficients.
    Blendermann (1994) as Fossen (2021, Sec. 10.1.2) and MSS write it, with Hm = ALw / Loa:

        CDl = CDl_AF AFw / ALw,   den = 1 - delta / 2 (1 - CDl / CDt) sin^2(2 gamma_r)
        CX = -CDl_AF cos(gamma_r) / den,   CY = CDt sin(gamma_r) / den
        CK = kappa (sH / Hm) CY,   CN = (sL / Loa - 0.18 (gamma_r - pi / 2)) CY
        tau_w = 1/2 rho_a V_r^2 (CX AFw, CY ALw, CN ALw Loa)

    with CDl_AF the bow value for |gamma_r| <= pi / 2, else the stern value.
    """
    c = vessel_no if isinstance(vessel_no, BlendermannCoefficients) else blendermann_type(
        vessel_no)
    gamma = _finite_array("gamma_r", gamma_r)
    speed = _finite_array("V_r", V_r)
    if np.any(speed < 0):
        raise ValueError(f"V_r (relative wind speed) must be >= 0 m/s, got {V_r!r}")
    for name, value in (("AFw", AFw), ("ALw", ALw), ("Loa", Loa)):
        check_positive(name, value)
    check_finite("sH", sH)
    check_finite("sL", sL)
    w = windage_record(Windage(AFw, ALw, sH, sL, Loa, c))
    out = broadcast_call(blendermann_many, 7, w, gamma, speed)
    CX, CY, CK, CN, *tau = out
    return BlendermannLoads(np.stack(tau), CX, CY, CK, CN)


def relative_wind(wind_velocity, psi, u, v) -> tuple[np.ndarray, np.ndarray]:
    """Speed V_rw (m/s) and angle of attack gamma_rw (rad, 0 = on the bow, positive from
    port, in (-pi, pi]) of the wind relative to a hull at heading ``psi`` moving at body
    velocity (u, v) over ground (body y to port).

    Fossen (2021, Sec. 10.1): u_rw = u - u_w, v_rw = v - v_w with (u_w, v_w) the wind
    over ground in the body frame, V_rw = sqrt(u_rw^2 + v_rw^2), gamma_rw = -atan2(v_rw, u_rw)
    with v to starboard; with v to port that is atan2(v_rw, u_rw).
    """
    east, north = np.asarray(wind_velocity[0], float), np.asarray(wind_velocity[1], float)
    c, s = np.cos(psi), np.sin(psi)
    u_rw = u - (c * east + s * north)
    v_rw = v - (c * north - s * east)
    return np.hypot(u_rw, v_rw), np.arctan2(v_rw, u_rw)


def wind_loads(windage: Windage, wind_velocity, psi, u, v) -> np.ndarray:
    """Wind force and moment (X, Y, N) in N, N, N m on a hull in this package's body frame
    (y to port, N counter-clockwise), from the relative wind (`relative_wind`) and
    Blendermann's coefficients (`blendermann94`).

    Blendermann's formulas are for 0 <= gamma <= pi; a wind from starboard (gamma < 0) is
    the mirror image of one from port: CX is even in gamma, CY and CN odd. Fossen's Y and N
    (y to starboard, N clockwise seen from above) change sign into this frame, so
    (X, Y, N) = (X_F(|gamma|), -s Y_F(|gamma|), -s N_F(|gamma|)) with s = 1 for a wind from
    port (gamma >= 0), -1 from starboard. Arrays broadcast (one entry per environment);
    shape (3, ...).
    """
    east, north = wind_velocity
    return broadcast_call(wind_load_many, 3, windage_record(windage), east, north, psi, u, v)


NORSOK_BAND_HZ = (1.0 / 600.0, 0.5)
"""Default gust band (Hz): from 10-minute variations (slower ones belong to the mean over an
episode) to 0.5 Hz (faster ones average out over a hull of a few metres)."""


def norsok_wind_spectrum(f, mean_speed: float, height: float = 10.0) -> np.ndarray:
    """NORSOK N-003 (1999) / Froya wind spectrum S(f) (m^2/s^2 per Hz) of the along-wind gust
    at ``height`` z (m) for a 1-hour mean wind ``mean_speed`` U0 at 10 m (m/s); one of the
    gust spectra Fossen (2021, Sec. 10.1) discusses, also in DNV-RP-C205 and ISO 19901-1:

        S(f) = 320 (U0 / 10)^2 (z / 10)^0.45 / (1 + x^n)^(5 / (3 n)),
        x = 172 f (z / 10)^(2/3) (U0 / 10)^(-3/4),   n = 0.468.
    """
    freq = _finite_array("f", f)
    if np.any(freq < 0):
        raise ValueError(f"wind spectrum frequencies must be >= 0 Hz, got {f!r}")
    u0 = check_non_negative("mean wind speed", mean_speed)
    z = check_positive("height", height)
    return _norsok(freq, u0, z)


def _norsok(freq: np.ndarray, u0: float, z: float) -> np.ndarray:
    """`norsok_wind_spectrum` of checked arguments (what a realization calls every episode)."""
    if u0 == 0.0:
        return np.zeros_like(freq)
    n = 0.468
    x = 172.0 * freq * (z / 10.0) ** (2.0 / 3.0) * (u0 / 10.0) ** -0.75
    return 320.0 * (u0 / 10.0) ** 2 * (z / 10.0) ** 0.45 / (1.0 + x**n) ** (5.0 / (3.0 * n))


@dataclasses.dataclass(frozen=True, eq=False)
class WindRealization:
    """One realization of a `WindField`: the mean wind plus a sum of gust harmonics."""

    mean_velocity: tuple[float, float]
    """Mean wind over ground (east, north), m/s."""
    frequencies: np.ndarray
    """Gust component frequencies f_i (Hz)."""
    amplitudes: np.ndarray
    """Gust component amplitudes sqrt(2 S(f_i) df) (m/s)."""
    phases: np.ndarray
    """Gust component phases (rad)."""

    def speed(self, t) -> np.ndarray:
        """Along-wind speed V(t) = V_mean + sum_i a_i cos(2 pi f_i t + phi_i) (m/s); may dip
        below zero (the wind then blows backwards) when the gusts exceed the mean."""
        t = np.asarray(t, float)
        mean = math.hypot(*self.mean_velocity)
        angles = 2.0 * math.pi * self.frequencies * t[..., None] + self.phases
        return mean + np.sum(self.amplitudes * np.cos(angles), axis=-1)

    def gust_rows(self) -> np.ndarray:
        """The gust harmonics as `usv_mujoco.vessel.weather.GUST` rows, for the kernels."""
        rows = np.zeros(len(self.frequencies), GUST)
        rows["omega"] = 2.0 * math.pi * self.frequencies
        rows["amplitude"], rows["phase"] = self.amplitudes, self.phases
        return rows

    def velocity(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Wind over ground (east, north) at time(s) ``t`` (s), m/s; the gusts are along the
        mean wind (the NORSOK spectrum is the along-wind one)."""
        east, north = self.mean_velocity
        mean = math.hypot(east, north)
        c, s = (east / mean, north / mean) if mean > 0 else (1.0, 0.0)
        speed = self.speed(t)
        return c * speed, s * speed


@dataclasses.dataclass(frozen=True)
class WindField:
    """A wind: mean speed and direction plus gusts from the NORSOK spectrum."""

    mean_speed: float
    """1-hour mean wind speed at 10 m, U0 (m/s), >= 0; Blendermann's loads take it as V_w."""
    direction: float = 0.0
    """Where the wind blows to (rad, counter-clockwise from world +x, east)."""
    gust_components: int = 32
    """Number of gust harmonics; 0: a steady wind."""
    gust_band: tuple[float, float] = NORSOK_BAND_HZ
    """Frequency band of the gusts (Hz)."""

    def __post_init__(self) -> None:
        check_non_negative("WindField.mean_speed (m/s)", self.mean_speed)
        check_finite("WindField.direction (rad)", self.direction)
        n = self.gust_components
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"WindField.gust_components must be an integer >= 0, got {n!r}")
        low, high = (check_finite("WindField.gust_band (Hz)", f) for f in self.gust_band)
        if not 0.0 < low < high:
            raise ValueError(f"WindField.gust_band must be (low, high) with 0 < low < high Hz, "
                             f"got {self.gust_band!r}")

    @property
    def mean_velocity(self) -> tuple[float, float]:
        """Mean wind over ground (east, north), m/s."""
        return (self.mean_speed * math.cos(self.direction),
                self.mean_speed * math.sin(self.direction))

    def realize(self, rng: np.random.Generator | np.random.RandomState) -> WindRealization:
        """A seeded realization: `gust_band` cut into `gust_components` bins of equal width
        in log f (the spectrum falls over decades, so equal widths in f would leave its
        energetic low end to one bin), in each one frequency drawn uniformly (the gusts
        never repeat: the frequencies share no period), amplitude sqrt(2 S(f_i) df_i) of
        `norsok_wind_spectrum` with df_i the bin's width, and a uniform phase. Draws, in
        order: the frequencies' offsets, then the phases."""
        n = self.gust_components
        lows, widths = self._bins
        freqs = lows + rng.random(n) * widths
        phases = 2.0 * math.pi * rng.random(n)
        amps = np.sqrt(2.0 * _norsok(freqs, float(self.mean_speed), 10.0) * widths)
        return WindRealization(self.mean_velocity, freqs, amps, phases)

    @functools.cached_property
    def _bins(self) -> tuple[np.ndarray, np.ndarray]:
        """The gust bins' low ends and widths (Hz), equal in log f: what every realization
        shares, computed once."""
        edges = np.geomspace(*self.gust_band, self.gust_components + 1)
        lows, widths = edges[:-1], np.diff(edges)
        lows.flags.writeable = widths.flags.writeable = False
        return lows, widths
