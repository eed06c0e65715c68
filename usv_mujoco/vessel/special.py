"""Compiled special functions of the wave loads: Bessel's I1 and K1 (scaled), sinc and the
spherical Bessel j1 of a wave's mean over a hull, and a cosine and sine by exact argument
reduction and series, written without branches so that `usv_mujoco.vessel.weather`'s loops
over wave components run in the processor's vector units.
"""

from __future__ import annotations

import math

from numba import njit, vectorize


@vectorize(["float64(float64)"], cache=True)
def bessel_i1e(x):
    """exp(-x) I1(x) for x > 0, Abramowitz & Stegun (1964) 9.8.3-9.8.4 (error < 3e-7); a
    ufunc."""
    if x < 3.75:
        t2 = (x / 3.75) ** 2
        return x * (0.5 + t2 * (0.87890594 + t2 * (0.51498869 + t2 * (0.15084934 + t2 * (
            0.02658733 + t2 * (0.00301532 + t2 * 0.00032411)))))) * math.exp(-x)
    y = 3.75 / x
    return (0.39894228 + y * (-0.03988024 + y * (-0.00362018 + y * (0.00163801 + y * (
        -0.01031555 + y * (0.02282967 + y * (-0.02895312 + y * (0.01787654 + y * (
            -0.00420059))))))))) / math.sqrt(x)


@vectorize(["float64(float64)"], cache=True)
def bessel_k1e(x):
    """exp(x) K1(x) for x > 0, Abramowitz & Stegun (1964) 9.8.7-9.8.8 (error < 3e-7); a
    ufunc."""
    if x <= 2.0:
        y = x * x / 4.0
        return (math.log(x / 2.0) * bessel_i1e(x) * math.exp(x) + (1.0 / x) * (1.0 + y * (
            0.15443144 + y * (-0.67278579 + y * (-0.18156897 + y * (-0.01919402 + y * (
                -0.00110404 + y * (-0.00004686)))))))) * math.exp(x)
    y = 2.0 / x
    return (1.25331414 + y * (0.23498619 + y * (-0.03655620 + y * (0.01504268 + y * (
        -0.00780353 + y * (0.00325614 + y * (-0.00068245))))))) / math.sqrt(x)


_J1_SERIES_RANGE = 1.0
"""Below this |p| `sinc_and_j1` sums j1's series (to within 1e-16), where (sin p - p cos p) /
p^2 would lose digits by cancellation."""
_SINC = tuple((-1) ** n / math.factorial(2 * n + 1) for n in range(13))
_J1 = tuple((-1) ** n * 2 * (n + 1) / math.factorial(2 * n + 3) for n in range(12))
_COS = tuple((-1) ** n / math.factorial(2 * n) for n in range(13))


@njit(cache=True)
def _sinc_series(x2: float) -> float:
    """sin(x) / x from x^2, `_SINC` by Estrin's scheme (its products are independent of one
    another, so they overlap in the processor instead of waiting in a chain)."""
    x4 = x2 * x2
    x8 = x4 * x4
    x16 = x8 * x8
    return ((((_SINC[0] + _SINC[1] * x2) + x4 * (_SINC[2] + _SINC[3] * x2)) + x8 * ((_SINC[4] +
        _SINC[5] * x2) + x4 * (_SINC[6] + _SINC[7] * x2))) + x16 * (((_SINC[8] +
        _SINC[9] * x2) + x4 * (_SINC[10] + _SINC[11] * x2)) + x8 * _SINC[12]))


@njit(cache=True)
def _j1_series(x2: float) -> float:
    """j1(x) / x from x^2, `_J1` by Estrin's scheme."""
    x4 = x2 * x2
    x8 = x4 * x4
    x16 = x8 * x8
    return ((((_J1[0] + _J1[1] * x2) + x4 * (_J1[2] + _J1[3] * x2)) + x8 * ((_J1[4] +
        _J1[5] * x2) + x4 * (_J1[6] + _J1[7] * x2))) + x16 * ((_J1[8] + _J1[9] * x2) +
        x4 * (_J1[10] + _J1[11] * x2)))


@njit(cache=True)
def _cos_series(x2: float) -> float:
    """cos(x) from x^2, `_COS` by Estrin's scheme."""
    x4 = x2 * x2
    x8 = x4 * x4
    x16 = x8 * x8
    return ((((_COS[0] + _COS[1] * x2) + x4 * (_COS[2] + _COS[3] * x2)) + x8 * ((_COS[4] +
        _COS[5] * x2) + x4 * (_COS[6] + _COS[7] * x2))) + x16 * (((_COS[8] + _COS[9] * x2) +
        x4 * (_COS[10] + _COS[11] * x2)) + x8 * _COS[12]))


@njit(cache=True, error_model="numpy")
def sinc_and_j1(p: float, cos_p: float, sin_p: float) -> tuple[float, float]:
    """sin(p) / p and j1(p) = (sin p - p cos p) / p^2 from p's cosine and sine: the means over
    a hull of cos and of x sin of a wave along it. Each is a choice between two values both
    computed (sinc(0) = 1; j1 by `_J1` below `_J1_SERIES_RANGE`), not a branch, so that a loop
    of them runs in the processor's vector units."""
    p2 = p * p
    sinc = sin_p / p if p != 0.0 else 1.0
    j1 = p * _j1_series(p2) if p2 < _J1_SERIES_RANGE**2 else (sin_p - p * cos_p) / p2
    return sinc, j1


_PI_HIGH = float.fromhex("0x1.921fb544p+1")
"""pi's leading 32 bits: n pi_high is exact for |n| < 2^21, so theta - n pi_high is too."""
_PI_LOW = 1.2154201013012384e-10
"""The rest of pi to double precision: pi_high + pi_low = pi within 1e-26 (math.pi itself is
1.2e-16 off, which n times over would cost 1e-14 at |theta| ~ 1000)."""
_REDUCED_RANGE = 2.0**20 * math.pi
"""Below this |theta| (rad) the reduction is exact (n pi_high exact): `cos_reduced` reduces
the argument itself there and calls the library above; `cos_and_sin` reduces it
everywhere (beyond, its error stays below the rounding theta itself carries, 0.3 of an ulp of
theta at 1e9-1e15 rad, measured)."""


@njit(cache=True)
def _reduced(theta: float) -> tuple[float, float]:
    """r = theta - n pi in [-pi/2, pi/2] by Cody and Waite's (1980) two-part pi (exact but for
    the last rounding), n the nearest integer to theta / pi, and (-1)^n."""
    n = math.floor(theta * (1.0 / math.pi) + 0.5)
    return (theta - n * _PI_HIGH) - n * _PI_LOW, 1.0 - 4.0 * (0.5 * n - math.floor(0.5 * n))


@njit(cache=True)
def cos_reduced(theta: float) -> float:
    """cos(theta) of any theta: `_COS` of the reduced argument (within 5e-16 of the library's
    cosine and a third of its cost) below `_REDUCED_RANGE`."""
    if abs(theta) >= _REDUCED_RANGE:
        return math.cos(theta)
    r, sign = _reduced(theta)
    return sign * _cos_series(r * r)


@njit(cache=True)
def cos_and_sin(theta: float) -> tuple[float, float]:
    """cos(theta) and sin(theta): `_COS` and `_SINC` of the reduced argument, within 5e-16 of
    the library's below `_REDUCED_RANGE` (and measured so to 1e7 rad); no branch, so that a
    loop of them runs in the processor's vector units."""
    r, sign = _reduced(theta)
    r2 = r * r
    return sign * _cos_series(r2), sign * r * _sinc_series(r2)
