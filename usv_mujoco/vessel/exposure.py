"""What the wind and the waves act on: a hull's windage and its pontoons (SI units).

`VesselParams` holds one of each (`usv_mujoco.vessel.params`); the presets' come from the
Otter's published dimensions (`otter_windage`, `otter_pontoons`), Froude-scaled for the paper's
boat. `BLENDERMANN_TYPES` is Blendermann's (1994) table of 17 vessel types as MSS's
``blendermann94.m`` holds it (Fossen 2021, Sec. 10.1.2).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

AIR_DENSITY_KG_M3 = 1.224
"""Density of air (kg/m^3), MSS ``blendermann94.m``'s rho_a (air at 20 C)."""
OTTER_LENGTH_M = 2.0
"""The Otter's length overall (m; MSS ``otter.m``, PVS ``otter.py``)."""


def check_finite(name: str, value) -> float:
    """``value`` as a float; ValueError naming it unless it is a finite number."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number, got {value!r}") from err
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def check_positive(name: str, value) -> float:
    """``value`` as a float; ValueError naming it unless it is finite and > 0."""
    x = check_finite(name, value)
    if x <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def check_non_negative(name: str, value) -> float:
    """``value`` as a float; ValueError naming it unless it is finite and >= 0."""
    x = check_finite(name, value)
    if x < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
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
            check_positive(f"BlendermannCoefficients.{name}", getattr(self, name))
        delta = check_finite("BlendermannCoefficients.delta", self.delta)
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
            check_positive(f"Windage.{name}", getattr(self, name))
        for name in ("centroid_height", "centroid_forward"):
            check_finite(f"Windage.{name}", getattr(self, name))
        if not isinstance(self.coefficients, BlendermannCoefficients):
            raise ValueError(f"Windage.coefficients must be BlendermannCoefficients, got "
                             f"{self.coefficients!r}")

    def froude_scaled(self, scale: float) -> Windage:
        """This windage scaled down by ``scale`` (lambda = full size / model size): lengths
        over lambda, areas over lambda^2; the coefficients are dimensionless."""
        lam = check_positive("Froude scale factor", scale)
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
                   centroid_forward=0.0, length_overall=OTTER_LENGTH_M)


@dataclasses.dataclass(frozen=True)
class Pontoons:
    """The two pontoons of a twin hull, what the wave loads integrate over (m)."""

    offset: float
    """Distance of each pontoon's centre line from the hull's centre line (m)."""
    beam: float
    """Beam of one pontoon (m): the width of a bow that reflects head waves."""

    def __post_init__(self) -> None:
        for name in ("offset", "beam"):
            object.__setattr__(self, name, check_positive(f"Pontoons.{name} (m)",
                                                          getattr(self, name)))

    def froude_scaled(self, scale: float) -> Pontoons:
        """These pontoons scaled down by ``scale`` (lambda = full size / model size)."""
        lam = check_positive("Froude scale factor", scale)
        return Pontoons(self.offset / lam, self.beam / lam)


def otter_pontoons() -> Pontoons:
    """The Otter's pontoons: MSS ``otter.m``'s y_pont = 0.395 m and B_pont = 0.25 m."""
    return Pontoons(offset=0.395, beam=0.25)
