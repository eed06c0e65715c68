"""Wind loads and wind fields as Fossen (2021, Sec. 10.1) writes them.

- `blendermann94` is MSS's ``LIBRARY/environment/blendermann94.m`` (Fossen's Marine Systems
  Simulator) line for line: Blendermann's (1994) wind coefficients CX, CY, CK, CN of his 17
  vessel types and the loads tau_w = (X, Y, N), in Fossen's frames (body y to starboard, yaw
  clockwise seen from above, gamma_r the relative wind's angle of attack, 0 on the bow).
- `Windage` holds a hull's projected areas, their centroid and its Blendermann coefficients,
  with the Otter's (`Windage.preset`, derived in `otter_windage`) Froude-scaled for the paper's
  boat; `wind_loads` gives the loads in this package's frames (body y to port, yaw
  counter-clockwise) from the relative wind: wind over ground minus the vessel's velocity.
- `WindField` is a mean wind plus seeded gusts from the NORSOK N-003 (Froya) spectrum,
  `norsok_wind_spectrum`; `WindField.realize` draws one realization, a `WindRealization`.

Directions are those of the package: world x east, y north, angles counter-clockwise from +x,
and a wind's direction is where its velocity points (where the air goes), as for the current.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from usv_mujoco.vessel.params import PAPER_SCALE

AIR_DENSITY_KG_M3 = 1.224
"""Density of air (kg/m^3), MSS ``blendermann94.m``'s rho_a (air at 20 C)."""


def _finite(name: str, value) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number, got {value!r}") from err
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def _positive(name: str, value) -> float:
    x = _finite(name, value)
    if x <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def _non_negative(name: str, value) -> float:
    x = _finite(name, value)
    if x < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return x


def _finite_array(name: str, value) -> np.ndarray:
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be numbers, got {value!r}") from err
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x



@dataclasses.dataclass(frozen=True)
class BlendermannCoefficients:
    """Blendermann's (1994) wind-load parameters of one vessel type (Fossen 2021,
    Sec. 10.1.2)."""

    name: str
    """The vessel type, as MSS's ``blendermann94.m`` names it."""
    CDt: float
    """Transverse (beam-wind) drag coefficient CD_t, on the lateral area ALw (-)."""
    CDl_bow: float
    """Longitudinal drag coefficient CD_l,AF(0) for head winds, on the frontal area AFw (-)."""
    CDl_stern: float
    """Longitudinal drag coefficient CD_l,AF(pi) for following winds, on AFw (-)."""
    delta: float
    """Cross-force parameter delta (-), in [0, 1]."""
    kappa: float
    """Rolling-moment factor kappa (-)."""

    def __post_init__(self) -> None:
        for name in ("CDt", "CDl_bow", "CDl_stern", "kappa"):
            _positive(f"BlendermannCoefficients.{name}", getattr(self, name))
        delta = _finite("BlendermannCoefficients.delta", self.delta)
        if not 0.0 <= delta <= 1.0:
            raise ValueError(f"BlendermannCoefficients.delta must be in [0, 1], got {delta!r}")


_B = BlendermannCoefficients
BLENDERMANN_TYPES: tuple[BlendermannCoefficients, ...] = (
    _B("car carrier", 0.95, 0.55, 0.60, 0.80, 1.2),
    _B("cargo vessel, loaded", 0.85, 0.65, 0.55, 0.40, 1.7),
    _B("cargo vessel, container on deck", 0.85, 0.55, 0.50, 0.40, 1.4),
    _B("container ship, loaded", 0.90, 0.55, 0.55, 0.40, 1.4),
    _B("destroyer", 0.85, 0.60, 0.65, 0.65, 1.1),
    _B("diving support vessel", 0.90, 0.60, 0.80, 0.55, 1.7),
    _B("drilling vessel", 1.00, 0.5 * (0.70 + 1.00), 0.5 * (0.75 + 1.10), 0.10, 1.7),
    _B("ferry", 0.90, 0.45, 0.50, 0.80, 1.1),
    _B("fishing vessel", 0.95, 0.70, 0.70, 0.40, 1.1),
    _B("liquified natural gas tanker", 0.70, 0.60, 0.65, 0.50, 1.1),
    _B("offshore supply vessel", 0.90, 0.55, 0.80, 0.55, 1.2),
    _B("passenger liner", 0.90, 0.40, 0.40, 0.80, 1.2),
    _B("research vessel", 0.85, 0.55, 0.65, 0.60, 1.4),
    _B("speed boat", 0.90, 0.55, 0.60, 0.60, 1.1),
    _B("tanker, loaded", 0.70, 0.90, 0.55, 0.40, 3.1),
    _B("tanker, in ballast", 0.70, 0.75, 0.55, 0.40, 2.2),
    _B("tender", 0.85, 0.55, 0.55, 0.65, 1.1),
)
"""Blendermann's 17 vessel types in MSS's order (``vessel_no`` = index + 1), the table of
``blendermann94.m`` (Fossen 2021, Sec. 10.1.2; for the drilling vessel MSS takes the middle of
Blendermann's ranges 0.70-1.00 and 0.75-1.10)."""


def blendermann_type(vessel: int | str) -> BlendermannCoefficients:
    """One of `BLENDERMANN_TYPES` by MSS's ``vessel_no`` (1-17) or by name."""
    if isinstance(vessel, str):
        for coefficients in BLENDERMANN_TYPES:
            if coefficients.name == vessel:
                return coefficients
        raise ValueError(f"unknown Blendermann vessel type {vessel!r}; valid names: "
                         f"{[c.name for c in BLENDERMANN_TYPES]}")
    if isinstance(vessel, bool) or not isinstance(vessel, int | np.integer) or not (
            1 <= vessel <= len(BLENDERMANN_TYPES)):
        raise ValueError(f"Blendermann vessel_no must be an integer in 1..17, got {vessel!r}")
    return BLENDERMANN_TYPES[int(vessel) - 1]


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
        _positive(name, value)
    _finite("sH", sH)
    _finite("sL", sL)
    rho_a = AIR_DENSITY_KG_M3
    Hm = ALw / Loa
    CDlAF = np.where(np.abs(gamma) <= math.pi / 2, c.CDl_bow, c.CDl_stern)
    CDl = CDlAF * AFw / ALw
    den = 1 - 0.5 * c.delta * (1 - CDl / c.CDt) * np.sin(2 * gamma) ** 2
    CX = -CDlAF * np.cos(gamma) / den
    CY = c.CDt * np.sin(gamma) / den
    CK = c.kappa * (sH / Hm) * CY
    CN = (sL / Loa - 0.18 * (gamma - math.pi / 2)) * CY
    tau_X = 0.5 * CX * rho_a * speed**2 * AFw
    tau_Y = 0.5 * CY * rho_a * speed**2 * ALw
    tau_N = 0.5 * CN * rho_a * speed**2 * ALw * Loa
    return BlendermannLoads(np.stack(np.broadcast_arrays(tau_X, tau_Y, tau_N)), CX, CY, CK, CN)


@dataclasses.dataclass(frozen=True)
class Windage:
    """A hull's windage: its projected areas above the waterline and their centroid (SI units),
    and the Blendermann type whose coefficients it takes."""

    frontal_area: float
    """Frontal projected area AFw (m^2)."""
    lateral_area: float
    """Lateral projected area ALw (m^2)."""
    centroid_height: float
    """sH: height of ALw's centroid above the waterline (m)."""
    centroid_forward: float
    """sL: distance of ALw's centroid forward of the main section, Loa / 2 (m)."""
    length_overall: float
    """Loa (m)."""
    coefficients: BlendermannCoefficients = BLENDERMANN_TYPES[13]
    """Blendermann's coefficients; default his speed boat (type 14), the nearest of his
    types to a small open craft with a low superstructure."""

    def __post_init__(self) -> None:
        for name in ("frontal_area", "lateral_area", "length_overall"):
            _positive(f"Windage.{name}", getattr(self, name))
        for name in ("centroid_height", "centroid_forward"):
            _finite(f"Windage.{name}", getattr(self, name))
        if not isinstance(self.coefficients, BlendermannCoefficients):
            raise ValueError(f"Windage.coefficients must be BlendermannCoefficients, got "
                             f"{self.coefficients!r}")

    @classmethod
    def preset(cls, name: str = "paper") -> Windage:
        """The windage of a `usv_mujoco.vessel.params.VesselParams` preset: ``"otter"`` or
        ``"paper"`` (the Otter Froude-scaled by 2 to the 1 m hull)."""
        if name == "otter":
            return otter_windage()
        if name == "paper":
            return otter_windage().froude_scaled(PAPER_SCALE)
        raise ValueError(f"unknown windage preset {name!r}; valid presets: ['otter', 'paper']")

    def froude_scaled(self, scale: float) -> Windage:
        """This windage scaled down by ``scale`` (lambda = full size / model size): lengths
        over lambda, areas over lambda^2; the coefficients are dimensionless."""
        lam = _positive("Froude scale factor", scale)
        return dataclasses.replace(
            self, frontal_area=self.frontal_area / lam**2, lateral_area=self.lateral_area / lam**2,
            centroid_height=self.centroid_height / lam,
            centroid_forward=self.centroid_forward / lam,
            length_overall=self.length_overall / lam)


_OTTER_SILHOUETTE = (
    # (part, lateral width, frontal width, bottom, top above the waterline (m), solidity)
    ("pontoons", 2.00, 2 * 0.25, 0.0, 0.13, 1.0),
    ("deck housing", 1.10, 1.08, 0.13, 0.32, 1.0),
    ("mast frame and sensors", 0.70, 0.50, 0.32, 0.87, 0.3),
)


def otter_windage() -> Windage:
    """The Maritime Robotics Otter's windage, at its 25 kg payload draft, from its dimensions.

    Published: length 2.00 m and beam 1.08 m (MSS ``otter.m``; PVS ``otter.py``), pontoon beam
    0.25 m (``otter.m``'s ``B_pont``), overall height 1.065 m (Maritime Robotics' 200 x 108 x
    106.5 cm, quoted by the Norwegian Institute of Marine Research, hi.no report 60794, Fig. 4),
    draft 0.195 m at 80 kg (``otter.m``: (55 + 25) / 1025 / (2 0.4 0.25 2.0)), so the craft
    stands 1.065 - 0.195 = 0.87 m above the water. Read off MSS's photograph
    (``SIMULINK/figs/otter.jpg``, heights scaled by those 0.87 m): the pontoons' freeboard
    0.13 m, the deck housing up to 0.32 m over about 1.10 m of the length and the full beam,
    and above it the open mast frame with its sensors, about 0.70 m long and 0.50 m wide,
    counted at a solidity (filled fraction) of 0.3. Summed over those rectangles (the
    silhouette table in this module): AFw = 0.353 m^2, ALw = 0.585 m^2, its centroid sH =
    0.227 m above the waterline and sL = 0 (the parts are centred on midship); Loa = 2.0 m.
    The photograph readings make these estimates good to about 20 %, not measurements.
    """
    frontal = lateral = moment = 0.0
    for _, lateral_width, frontal_width, bottom, top, solidity in _OTTER_SILHOUETTE:
        height = top - bottom
        frontal += frontal_width * height * solidity
        part = lateral_width * height * solidity
        lateral += part
        moment += part * 0.5 * (bottom + top)
    return Windage(frontal_area=frontal, lateral_area=lateral, centroid_height=moment / lateral,
                   centroid_forward=0.0, length_overall=2.0)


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
    w = windage
    speed, gamma = relative_wind(wind_velocity, psi, u, v)
    loads = blendermann94(np.abs(gamma), speed, w.frontal_area, w.lateral_area,
                          w.centroid_height, w.centroid_forward, w.length_overall,
                          w.coefficients).tau_w
    side = np.where(gamma < 0, 1.0, -1.0)
    return np.stack((loads[0], side * loads[1], side * loads[2]))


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
    u0 = _non_negative("mean wind speed", mean_speed)
    z = _positive("height", height)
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
        _non_negative("WindField.mean_speed (m/s)", self.mean_speed)
        _finite("WindField.direction (rad)", self.direction)
        n = self.gust_components
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"WindField.gust_components must be an integer >= 0, got {n!r}")
        low, high = (_finite("WindField.gust_band (Hz)", f) for f in self.gust_band)
        if not 0.0 < low < high:
            raise ValueError(f"WindField.gust_band must be (low, high) with 0 < low < high Hz, "
                             f"got {self.gust_band!r}")

    @property
    def mean_velocity(self) -> tuple[float, float]:
        """Mean wind over ground (east, north), m/s."""
        return (self.mean_speed * math.cos(self.direction),
                self.mean_speed * math.sin(self.direction))

    def realize(self, rng: np.random.Generator) -> WindRealization:
        """A seeded realization: `gust_band` cut into `gust_components` bins of equal width
        in log f (the spectrum falls over decades, so equal widths in f would leave its
        energetic low end to one bin), in each one frequency drawn uniformly (the gusts
        never repeat: the frequencies share no period), amplitude sqrt(2 S(f_i) df_i) of
        `norsok_wind_spectrum` with df_i the bin's width, and a uniform phase. Draws, in
        order: the frequencies' offsets, then the phases."""
        n = self.gust_components
        edges = np.geomspace(*self.gust_band, n + 1)
        widths = np.diff(edges)
        freqs = edges[:-1] + rng.random(n) * widths
        phases = 2.0 * math.pi * rng.random(n)
        amps = np.sqrt(2.0 * norsok_wind_spectrum(freqs, self.mean_speed) * widths)
        return WindRealization(self.mean_velocity, freqs, amps, phases)
