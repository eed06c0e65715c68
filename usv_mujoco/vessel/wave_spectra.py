"""Wave spectra and directional spreading as Fossen's MSS toolbox computes them.

`wave_spectrum` is MSS's ``LIBRARY/environment/waveSpectrum.m`` (with ``torsetSpectrum.m`` for
kind 8) and `wave_directional_spectrum` its ``waveDirectionalSpectrum.m``, so a MATLAB script
ports line by line; `spreading_function` is the cos-2s spreading of Fossen (2021, Sec. 10.2)
that MSS uses with s = 1. Frequencies are in rad/s, S(w) in m^2 s.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np

GRAVITY_M_S2 = 9.81
"""Acceleration of gravity (m/s^2) of MSS's ``waveSpectrum.m``."""

SPECTRUM_TYPES: dict[int, tuple[str, tuple[str, ...]]] = {
    1: ("Bretschneider", ("A", "B")),
    2: ("Pierson-Moskowitz", ("Vwind20",)),
    3: ("ITTC-modified Pierson-Moskowitz", ("Hs", "T0")),
    4: ("ITTC-modified Pierson-Moskowitz", ("Hs", "T1")),
    5: ("ITTC-modified Pierson-Moskowitz", ("Hs", "Tz")),
    6: ("JONSWAP", ("Vwind10", "fetch")),
    7: ("JONSWAP", ("Hs", "w0", "gamma")),
    8: ("Torsethaugen", ("Hs", "w0")),
}
"""MSS's spectrum numbers: name and parameter list (``waveSpectrum.m``'s header)."""

_ITTC = {3: (487.0, 1949.0), 4: (173.0, 691.0), 5: (123.0, 495.0)}
"""A = a Hs^2 / T^4, B = b / T^4 of the ITTC-modified PM spectrum per period (Lloyd 1998)."""
_EPSILON = 1e-4
"""What MSS puts in place of a first frequency w[0] = 0 (rad/s)."""


def wave_spectrum(spectrum_type: int, parameters, w) -> np.ndarray:
    """Wave spectrum S(w) (m^2 s) at frequencies ``w`` (rad/s), as MSS's ``waveSpectrum``.

    ``spectrum_type`` and ``parameters`` as `SPECTRUM_TYPES` (Fossen 2021, Sec. 10.2;
    MSS's references: Lewis 1989, Lloyd 1998, Ochi 1998, DNV-RP-C205, Torsethaugen 1996):

    1. Bretschneider (A, B): S = A w^-5 exp(-B w^-4)
    2. Pierson-Moskowitz (V20): A = 8.1e-3 g^2, B = 0.74 (g / V20)^4
    3-5. ITTC-modified PM (Hs, T0 | T1 | Tz): A = (487 | 173 | 123) Hs^2 / T^4,
       B = (1949 | 691 | 495) / T^4
    6. JONSWAP (V10, fetch): x = g fetch / V10^2, w0 = 2 pi 3.5 (g / V10) x^-0.33,
       alpha = 0.076 x^-0.22, S = alpha g^2 w^-5 exp(-5/4 (w0 / w)^4) 3.3^r
    7. JONSWAP (Hs, w0, gamma), DNV: alpha = 5/16 Hs^2 w0^4 / g^2,
       S = (1 - 0.287 ln gamma) alpha g^2 w^-5 exp(-5/4 (w0 / w)^4) gamma^r; a gamma outside
       [1, 7] is replaced by DNV's gamma(2 pi / (w0 sqrt(Hs))) (with a warning unless 0)
    8. Torsethaugen (Hs, w0): the two-peaked North Sea spectrum (`torsethaugen_spectrum`)

    with r = exp(-(w - w0)^2 / (2 (sigma w0)^2)), sigma = 0.07 below w0, 0.09 above. A first
    frequency of 0 is replaced by 1e-4 rad/s, as MSS does. Unlike MSS, bad values are a
    ValueError: Hs, A and gamma must be >= 0 (MSS would take a negative gamma to DNV's formula
    and square a negative Hs), every other parameter > 0, and w finite and > 0 past w[0].
    """
    kind, p = _check_spectrum(spectrum_type, parameters)
    W = _check_frequencies(w)
    g = GRAVITY_M_S2
    if kind in (1, 2, 3, 4, 5):
        if kind == 1:
            A, B = p[0], p[1]
        elif kind == 2:
            A, B = 8.1e-3 * g**2, 0.74 * (g / p[0]) ** 4
        else:
            a, b = _ITTC[kind]
            A, B = a * p[0] ** 2 / p[1] ** 4, b / p[1] ** 4
        return A * W**-5 * np.exp(-B / W**4)
    if kind == 6:
        xtilde = g * p[1] / p[0] ** 2
        w0 = 2 * math.pi * (3.5 * (g / p[0]) * xtilde**-0.33)
        alpha = 0.076 * xtilde**-0.22
        return _jonswap(alpha, w0, 3.3, W)
    if kind == 7:
        Hs, w0 = p[0], p[1]
        if Hs == 0.0:
            return np.zeros_like(W)
        gamma = _dnv_gamma(Hs, w0, p[2])
        alpha = (5 / 16) * Hs**2 * w0**4 / g**2
        return (1 - 0.287 * math.log(gamma)) * _jonswap(alpha, w0, gamma, W)
    return torsethaugen_spectrum(p[0], p[1], W)


def _jonswap(alpha: float, w0: float, gamma: float, W: np.ndarray) -> np.ndarray:
    """alpha g^2 w^-5 exp(-5/4 (w0 / w)^4) gamma^r, MSS's S1 .* S2."""
    sigma = np.where(W < w0, 0.07, 0.09)
    S1 = alpha * GRAVITY_M_S2**2 * W**-5 * np.exp(-(5 / 4) * (w0 / W) ** 4)
    S2 = gamma ** np.exp(-((W - w0) ** 2) / (2 * (sigma * w0) ** 2))
    return S1 * S2


def _dnv_gamma(Hs: float, w0: float, gamma: float) -> float:
    """The peak enhancement MSS uses: ``gamma`` if in [1, 7], else DNV-RP-C205's formula of
    k = 2 pi / (w0 sqrt(Hs)) (warning, as MSS does, unless gamma is 0)."""
    if 1 <= gamma <= 7:
        return gamma
    if gamma != 0:
        warnings.warn(f"JONSWAP gamma = {gamma} is outside its validity range [1, 7]; using "
                      f"the DNV formula", stacklevel=3)
    k = 2 * math.pi / (w0 * math.sqrt(Hs))
    if k <= 3.6:
        return 5.0
    if k <= 5:
        return math.exp(5.75 - 1.15 * k)
    return 1.0


def _check_spectrum(spectrum_type, parameters) -> tuple[int, tuple[float, ...]]:
    """The spectrum number and its parameters as floats; a clear error for bad ones."""
    if isinstance(spectrum_type, bool) or not isinstance(spectrum_type, int | np.integer) or (
            int(spectrum_type) not in SPECTRUM_TYPES):
        raise ValueError(f"spectrum_type must be one of 1..8 "
                         f"({', '.join(f'{k}: {v[0]}' for k, v in SPECTRUM_TYPES.items())}), "
                         f"got {spectrum_type!r}")
    kind = int(spectrum_type)
    name, names = SPECTRUM_TYPES[kind]
    values = np.atleast_1d(np.asarray(parameters, dtype=float)).ravel()
    if values.size < len(names) or not np.all(np.isfinite(values[:len(names)])):
        raise ValueError(f"spectrum {kind} ({name}) takes finite parameters {list(names)}, "
                         f"got {parameters!r}")
    p = tuple(float(x) for x in values[:len(names)])
    for label, x in zip(names, p, strict=True):
        if label == "Hs" and x < 0 or label in ("A", "gamma") and x < 0:
            raise ValueError(f"spectrum {kind} ({name}): {label} must be >= 0, got {x!r}")
        if label not in ("Hs", "A", "gamma") and x <= 0:
            raise ValueError(f"spectrum {kind} ({name}): {label} must be > 0, got {x!r}")
    return kind, p


def _check_frequencies(w) -> np.ndarray:
    """``w`` as a flat float array, its first entry 1e-4 if it is 0 (as MSS); all others must
    be finite and > 0."""
    W = np.array(w, dtype=float).ravel()
    if W.size == 0 or not np.all(np.isfinite(W)):
        raise ValueError(f"wave frequencies w must be a non-empty array of finite numbers "
                         f"(rad/s), got {w!r}")
    if W[0] == 0:
        W[0] = _EPSILON
    if np.any(W <= 0):
        raise ValueError(f"wave frequencies w must be > 0 rad/s (only w[0] may be 0), got "
                         f"{W[W <= 0][:3]}")
    return W


def torsethaugen_spectrum(Hs: float, w0: float, W) -> np.ndarray:
    """Torsethaugen's (1996) two-peaked spectrum S(w) (m^2 s), as MSS's ``torsetSpectrum.m``.

    The sum of a wind-sea and a swell peak, each a generalised JONSWAP shape (Torsethaugen,
    "Model for a doubly peaked wave spectrum", SINTEF STF22 A96204, 1996); which peak dominates
    depends on Tp = 2 pi / w0 against tf = 6.6 Hs^(1/3). Zero for Hs <= 0, and (as MSS) zero
    when the parameters leave the model's range and its formulas turn complex.
    """
    W = np.array(W, dtype=float).ravel()
    if W[0] == 0:
        W[0] = _EPSILON
    if not Hs > 0:
        return np.zeros_like(W)
    peaks = _torsethaugen_peaks(Hs, 2 * math.pi / w0)
    f = W / (2 * math.pi)
    S = sum(_torsethaugen_peak(f, *peak) for peak in peaks)
    if np.sum(np.imag(S)) != 0:
        warnings.warn("Torsethaugen spectrum input outside validity range, complex output set "
                      "to zero", stacklevel=2)
        return np.zeros_like(W)
    return np.real(S).astype(float)


def _torsethaugen_peak(f, tp, hs, n, m, gamma, g0, agamma) -> np.ndarray:
    """One peak's S(w): g0 A_gamma fn^-n exp(-(n / m) fn^-m) gamma^r Tp Hs^2 / 16 / (2 pi)
    with fn = f Tp, r = exp(-(fn - 1)^2 / (2 sigma^2)) (sigma 0.07 up to the last fn < 1, then
    0.09, as MSS indexes it)."""
    fn = f * tp
    below = np.nonzero(fn < 1)[0]
    last = below[-1] + 1 if below.size else 0
    sigma2 = np.full(fn.shape, 2 * 0.09**2)
    sigma2[:last] = 2 * 0.07**2
    ftest = np.exp(-(((fn - 1) ** 2) / sigma2))
    gamma_f = gamma**ftest
    gamma_s = fn ** (-n) * np.exp(-(n / m) * fn ** (-m))
    fdenorm = (tp * (hs**2)) / 16
    return g0 * agamma * gamma_s * gamma_f * fdenorm / (2 * math.pi)


def _torsethaugen_peaks(Hs: float, Tp: float) -> tuple[tuple, tuple]:
    """(Tp, Hs, n, m, gamma, g0, A_gamma) of the wind-sea and the swell peak (Torsethaugen
    1996, as ``torsetSpectrum.m``); complex where the formulas leave their range."""
    tf = 6.6 * Hs ** (1.0 / 3)
    if Tp < tf:  # predominant wind sea
        eps1 = (tf - Tp) / (tf - 2.0 * Hs**0.5)
        rpw = (1 - 0.7) * math.exp(-((eps1 / 0.5) ** 2)) + 0.7
        hsw, hss = rpw * Hs, math.sqrt(1.0 - rpw**2) * Hs
        tpw, tps = Tp, tf + 2.0
        sp = (2 * math.pi / 9.81) * hsw / (Tp**2)
        gammaw = 35.0 * (1 + 3.5 * math.exp(-Hs / 1.0)) * (sp**0.857)
        gammas = 1.0
        nw = 0.5 * math.sqrt(Hs) + 3.2
        mw = 4.0
        ns, ms = nw, max(mw, 1.0)
        g0w, g0s = _g0(nw, mw), _g0(ns, ms)
    else:  # predominant swell
        epsu = (Tp - tf) / (25 - tf)
        rps = (1.0 - 0.6) * math.exp(-((epsu / 0.3) ** 2)) + 0.6
        hss, hsw = rps * Hs, math.sqrt(1.0 - rps**2) * Hs
        tps = Tp
        ns = 0.5 * math.sqrt(Hs) + 3.2
        ms = 4.0
        nw = ns
        mw = 4.0 * (1 - 0.7 * math.exp(-Hs / 3.0))
        s4 = 0.08 * (1 - math.exp(-Hs / 3.0))
        g0w, g0s = _g0(nw, mw), _g0(ns, ms)
        tpw = ((g0w * hsw**2) / (16 * s4 * (0.4**nw))) ** (1.0 / (nw - 1.0))
        sf = (2 * math.pi / 9.81) * Hs / (tf**2)
        gammaw = 1.0
        gammas = 35.0 * (1 + 3.5 * math.exp(-Hs / 1.0)) * sf**0.857 * (1.0 + 6.0 * epsu)
    wind = (tpw, hsw, nw, mw, gammaw, g0w, _agamma(nw, mw, gammaw))
    swell = (tps, hss, ns, ms, gammas, g0s, _agamma(ns, ms, gammas))
    return wind, swell


def _g0(n: float, m: float) -> float:
    """Torsethaugen's normalising factor 1 / ((1 / m) Gamma((n - 1) / m) (n / m)^(-(n-1)/m))."""
    arg = (n - 1) / m
    if arg < 0:
        return 1.0 / ((1.0 / m) * math.gamma(arg) * ((n / m) ** (-arg)))
    return 1.0 / ((1.0 / m) * math.gamma(arg) / ((n / m) ** arg))


def _agamma(n: float, m: float, gamma: float) -> float | complex:
    """Torsethaugen's peak-enhancement normalisation (1 + f1 ln(gamma)^f2) / gamma, with f1, f2
    fitted in n and m; complex where ln(gamma) < 0 meets a fractional f2 (Python's power, as
    Octave's, turns complex there)."""
    b1m = 2.0 * (m**0.28) - 5.3
    c1m = -1.45 * (m**0.1) + 0.96
    a2m = 2.2 / (m**3.3) + 0.57
    b2m = -0.58 * (m**0.37) + 0.53
    c2m = -1.04 / (m**1.9) + 0.94
    f1 = 4.1 / (n - b1m) ** (-c1m) if c1m < 0 else 4.1 * (n - b1m) ** c1m
    f2 = a2m / n ** (-b2m) + c2m if b2m < 0 else a2m * n**b2m + c2m
    return (1 + f1 * math.log(gamma) ** f2) / gamma


def spreading_function(mu, s: int = 1) -> np.ndarray:
    """Directional spreading M(mu) = 2^(2s-1) s! (s-1)! / (pi (2s-1)!) cos^(2s)(mu) for
    |mu| <= pi / 2, else 0 (Fossen 2021, Sec. 10.2): the share of the wave energy travelling
    at angle mu to the main direction; it integrates to 1 over [-pi/2, pi/2]. MSS uses s = 1,
    M = (2 / pi) cos^2(mu)."""
    if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 1:
        raise ValueError(f"spreading exponent s must be an integer >= 1, got {s!r}")
    s = int(s)
    mu = np.asarray(mu, dtype=float)
    norm = 2 ** (2 * s - 1) * math.factorial(s) * math.factorial(s - 1) / (
        math.pi * math.factorial(2 * s - 1))
    return np.where(np.abs(mu) <= math.pi / 2, norm * np.cos(mu) ** (2 * s), 0.0)


class DirectionalSpectrum(NamedTuple):
    """What `wave_directional_spectrum` returns, in MSS's order."""

    S_M: np.ndarray
    """S(Omega) M(mu), frequencies x directions (m^2 s / rad)."""
    Omega: np.ndarray
    """One random frequency in each interval (rad/s)."""
    Amp: np.ndarray
    """Component amplitudes sqrt(2 S_M dOmega dmu) (m), frequencies x directions."""
    S: np.ndarray
    """S(Omega) (m^2 s)."""
    M: np.ndarray
    """M(mu), normalised so its trapezoid integral over mu is 1 (1 without spreading)."""
    mu: np.ndarray
    """Directions relative to the main one (rad; 0 without spreading)."""


def wave_directional_spectrum(spectrum: str, parameters, num_freq_intervals: int,
                              omega_max: float, spreading: bool = False,
                              num_directions: int = 16,
                              rng: np.random.Generator | None = None) -> DirectionalSpectrum:
    """MSS's ``waveDirectionalSpectrum``: a directional spectrum S(Omega) M(mu) on random
    frequencies and directions, and its component amplitudes.

    ``spectrum`` ``"Modified PM"`` (kind 5 with Tz = 0.710 T0, Fossen 2021, Eq. 10.61),
    ``"JONSWAP"`` (kind 7, needs w0 sqrt(Hs) <= 1.75) or ``"Torsethaugen"``; ``parameters``
    (Hs, w0) or (Hs, w0, gamma). Interval i of width dOmega = omega_max / num_freq_intervals
    holds one frequency drawn uniformly within it; with ``spreading``, num_directions
    directions likewise within intervals of pi / (num_directions - 1) around -pi/2 ..
    pi/2 (clipped to it), with M = (2 / pi) cos^2(mu) normalised by its trapezoid integral.
    ``rng.random`` is drawn once per direction, then once per frequency (MSS's ``rand()``
    order).
    """
    if spectrum not in ("Modified PM", "JONSWAP", "Torsethaugen"):
        raise ValueError(f"spectrum must be 'Modified PM', 'JONSWAP' or 'Torsethaugen', got "
                         f"{spectrum!r}")
    for name, value in (("num_freq_intervals", num_freq_intervals),
                        ("num_directions", num_directions)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 2:
            raise ValueError(f"{name} must be an integer >= 2, got {value!r}")
    rng = np.random.default_rng() if rng is None else rng
    p = np.asarray(parameters, dtype=float).ravel()
    Hs, w0 = float(p[0]), float(p[1])
    if spreading:
        d_mu = math.pi / (num_directions - 1)
        mids = -math.pi / 2 + np.arange(num_directions) * d_mu
        mu = np.clip(mids + (rng.random(num_directions) - 0.5) * d_mu, -math.pi / 2,
                     math.pi / 2)
        M = (2 / math.pi) * np.cos(mu) ** 2
        M = M / (np.sum(np.diff(mu) * (M[:-1] + M[1:])) / 2)
    else:
        mu, M, d_mu = np.zeros(1), np.ones(1), 1.0
    d_omega = omega_max / num_freq_intervals
    mids = np.arange(num_freq_intervals) * d_omega + d_omega / 2
    Omega = mids + (rng.random(num_freq_intervals) - 0.5) * d_omega
    if spectrum == "Modified PM":
        S = wave_spectrum(5, [Hs, 0.710 * 2 * math.pi / w0], Omega)
    elif spectrum == "JONSWAP":
        if w0 * math.sqrt(Hs) < 0 or w0 * math.sqrt(Hs) > 1.75:
            raise ValueError(f"JONSWAP needs w0 sqrt(Hs) <= 1.75 (1.25..1.75 recommended), got "
                             f"{w0 * math.sqrt(Hs)!r}")
        S = wave_spectrum(7, [Hs, w0, *p[2:3]], Omega)
    else:
        S = wave_spectrum(8, [Hs, w0], Omega)
    S_M = np.outer(S, M)
    return DirectionalSpectrum(S_M, Omega, np.sqrt(2 * S_M * d_omega * d_mu), S, M, mu)
