"""Waves: MSS's spectra and directional spectrum against Octave, spreading, sea-state records,
and the first- and second-order loads on the hull.

The reference (tests/data/mss_reference.json, provenance in tests/data/README.md) is MSS's
``waveSpectrum.m`` for every kind 1-8 and ``waveDirectionalSpectrum.m`` with its ``rand()``
draws recorded, so they can be replayed here.
"""

from __future__ import annotations

import json
import math
import warnings
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.special import bessel_i1e, bessel_k1e
from usv_mujoco.vessel.wave_spectra import (
    SPECTRUM_TYPES,
    spreading_function,
    wave_directional_spectrum,
    wave_spectrum,
)
from usv_mujoco.vessel.waves import (
    SeaState,
    WaveField,
    drift_loads,
    wave_loads,
)
from usv_mujoco.vessel.weather import (
    _wave_sums,
    reflection_coefficient,
    wave_hull_record,
    wave_terms,
)

REFERENCE = Path(__file__).resolve().parent / "data" / "mss_reference.json"
RTOL = 1e-9
"""The issue's tolerance against MSS."""
HULL = VesselParams.preset("paper")
AT_REST = (0.0, 0.0, 0.0)


@cache
def reference() -> dict:
    return json.loads(REFERENCE.read_text())


def _spectrum_id(case: dict) -> str:
    return f"type{case['spectrum_type']}-{case['parameters']}"


@pytest.mark.parametrize("case", reference()["wave_spectrum"], ids=_spectrum_id)
def test_wave_spectrum_matches_mss(case):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # none of the reference cases is out of range
        S = wave_spectrum(case["spectrum_type"], case["parameters"], case["w"])
    np.testing.assert_allclose(S, case["S"], rtol=RTOL, atol=0)
    assert np.count_nonzero(S) > 0.9 * S.size


def test_reference_covers_every_spectrum_kind():
    assert {c["spectrum_type"] for c in reference()["wave_spectrum"]} == set(SPECTRUM_TYPES)


class _Replay:
    """Hands out MSS's recorded ``rand()`` draws in the order they were made."""

    def __init__(self, draws):
        self._draws = list(draws)

    def random(self, n):
        out, self._draws = np.array(self._draws[:n]), self._draws[n:]
        return out


@pytest.mark.parametrize("case", reference()["wave_directional_spectrum"],
                         ids=lambda c: c["spectrum"])
def test_wave_directional_spectrum_matches_mss(case):
    out = wave_directional_spectrum(case["spectrum"], case["parameters"],
                                    case["num_freq_intervals"], case["omega_max"],
                                    case["spreading"], case["num_directions"],
                                    _Replay(case["uniforms"]))
    for name in ("Omega", "S", "M", "mu"):
        np.testing.assert_allclose(np.ravel(getattr(out, name)), case[name], rtol=RTOL, atol=0,
                                   err_msg=name)
    for name in ("S_M", "Amp"):
        np.testing.assert_allclose(getattr(out, name).ravel(), case[name], rtol=RTOL, atol=0,
                                   err_msg=name)


@pytest.mark.parametrize("s", [1, 2, 3, 5, 10])
def test_spreading_function_integrates_to_one(s):
    mu = np.linspace(-math.pi / 2, math.pi / 2, 200001)
    assert np.trapezoid(spreading_function(mu, s), mu) == pytest.approx(1.0, abs=1e-9)
    assert spreading_function(np.array([-2.0, 2.0]), s).tolist() == [0.0, 0.0]


def _binned_spectrum(eta: np.ndarray, dt: float, edges: np.ndarray) -> np.ndarray:
    """The record's sample spectrum (m^2 s) averaged over each interval of ``edges``."""
    n = eta.size
    power = np.abs(np.fft.rfft(eta)) ** 2 * 2.0 / n**2  # one-sided: sum = variance
    w = 2.0 * math.pi * np.fft.rfftfreq(n, dt)
    energy = np.histogram(w, bins=edges, weights=power)[0]
    return energy / np.diff(edges)


@pytest.mark.parametrize(("kind", "parameters"), [
    (3, (0.1, 1.2)), (7, (0.1, 5.0, 3.3)), (8, (0.1, 3.0)), (8, (2.0, 0.4)), (5, (2.0, 6.0))])
def test_a_long_record_has_its_target_spectrum(kind, parameters):
    sea = SeaState(kind, parameters, direction=0.4, spreading=1, components=120)
    field = sea.realize(np.random.default_rng(11))
    low, high = sea.frequency_band()
    dt = 0.2 * math.pi / high
    t = np.arange(2**16) * dt
    eta = field.elevation(1.5, -2.0, t)
    w = np.linspace(low, high, 100001)
    target = sea.spectrum(w)
    hs_target = 4.0 * math.sqrt(np.trapezoid(sea.spectrum(np.linspace(1e-3, 60.0, 200001)),
                                             np.linspace(1e-3, 60.0, 200001)))
    assert 4.0 * eta.std() == pytest.approx(hs_target, rel=0.03)
    if kind in (3, 5, 7, 8):
        assert hs_target == pytest.approx(parameters[0], rel=0.03)
    # The sample spectrum band-averaged over 40 bins of the band (3 components each), the
    # usual smoothing of a periodogram: its shape and peak against the target's.
    edges = np.linspace(low, high, 41)
    sample = _binned_spectrum(eta, dt, edges)
    expected = np.array([np.trapezoid(sea.spectrum(np.linspace(a, b, 201)),
                                      np.linspace(a, b, 201)) / (b - a)
                         for a, b in zip(edges[:-1], edges[1:], strict=True)])
    assert np.linalg.norm(sample - expected) < 0.05 * np.linalg.norm(expected)
    target_peak = np.searchsorted(edges, w[np.argmax(target)]) - 1
    assert abs(int(np.argmax(sample)) - target_peak) <= 1


def test_the_record_does_not_repeat_within_an_episode():
    sea = SeaState(3, (0.1, 1.2), components=64)
    low, high = sea.frequency_band()
    period = 2.0 * math.pi / ((high - low) / sea.components)
    field = sea.realize(np.random.default_rng(5))
    t = np.arange(0.0, 5.0 * period, 0.01)
    a, b = field.elevation(0.0, 0.0, t), field.elevation(0.0, 0.0, t + period)
    # Equally spaced frequencies would repeat exactly after this period (correlation 1).
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.3


def test_realizations_are_seeded_and_vectorised():
    sea = SeaState(7, (0.1, 5.0, 3.3), direction=1.0, components=32)
    a, b = sea.realize(np.random.default_rng(2)), sea.realize(np.random.default_rng(2))
    np.testing.assert_array_equal(a.phase, b.phase)
    assert not np.array_equal(a.phase, sea.realize(np.random.default_rng(3)).phase)
    x, y = np.meshgrid(np.linspace(-5, 5, 4), np.linspace(-3, 3, 3))
    grid = a.elevation(x, y, 7.5)
    assert grid.shape == (3, 4)
    one = sum(amp * math.cos(w * 7.5 - w * w / 9.81 * (x[1, 2] * math.cos(d) + y[1, 2]
                                                        * math.sin(d)) + p)
              for amp, w, d, p in zip(a.amplitude, a.omega, a.direction, a.phase, strict=True))
    assert grid[1, 2] == pytest.approx(one, rel=1e-12)
    long_crested = SeaState(7, (0.1, 5.0, 3.3), direction=1.0, spreading=0).realize(
        np.random.default_rng(2))
    assert np.all(long_crested.direction == 1.0)


def test_orbital_velocity_and_acceleration_are_those_of_airy_waves():
    field = SeaState(3, (0.1, 1.2), direction=-0.7, spreading=0, components=16).realize(
        np.random.default_rng(8))
    t, h = 3.2, 1e-5
    ve, vn = field.velocity(0.4, 0.9, t)
    ae, an = field.acceleration(0.4, 0.9, t)
    ve2, vn2 = field.velocity(0.4, 0.9, t + h)
    ve1, vn1 = field.velocity(0.4, 0.9, t - h)
    assert (ae, an) == pytest.approx(((ve2 - ve1) / (2 * h), (vn2 - vn1) / (2 * h)), rel=1e-6)
    # Long-crested deep-water waves: horizontal velocity omega a cos(theta) along the travel,
    # in phase with the elevation (crests move with the waves).
    one = WaveField.regular(0.03, 4.0, direction=-0.7, phase=0.2)
    speed = np.hypot(*one.velocity(0.0, 0.0, 0.0))
    assert speed == pytest.approx(4.0 * one.elevation(0.0, 0.0, 0.0), rel=1e-12)
    assert np.arctan2(*one.velocity(0.0, 0.0, 0.0)[::-1]) == pytest.approx(-0.7)
    # Averaged over a draft T, e^(kz) becomes (1 - e^(-kT)) / (kT).
    k, draft = 16.0 / 9.81, 0.1
    assert one.depth_factor(draft)[0] == pytest.approx((1 - math.exp(-k * draft)) / (k * draft))


def test_jonswap_gamma_outside_its_range_takes_dnvs_formula_with_a_warning():
    w = np.linspace(0.2, 3.0, 50)
    with pytest.warns(UserWarning, match="gamma = 8.0"):
        outside = wave_spectrum(7, [3.0, 0.8, 8.0], w)
    np.testing.assert_array_equal(outside, wave_spectrum(7, [3.0, 0.8, 0.0], w))


def test_a_calm_sea_and_zero_amplitudes_give_exactly_zero_loads():
    calm = SeaState(3, (0.0, 1.2)).realize(np.random.default_rng(0))
    assert np.all(calm.amplitude == 0.0)
    pose = (np.array([0.0, 3.0]), np.array([1.0, -2.0]), np.array([0.3, -2.0]))
    nu = (np.array([1.0, -0.2]), np.array([0.1, 0.3]), np.array([0.2, -0.1]))
    loads = wave_loads(calm, HULL, pose, nu, np.array([0.0, 12.5]))
    assert np.all(loads.first_order == 0.0) and np.all(loads.drift == 0.0)
    assert np.all(calm.elevation(pose[0], pose[1], 4.0) == 0.0)


def test_first_order_load_in_long_waves_is_the_taylor_inertia_force():
    p = HULL
    wave_length = 40.0 * p.hull_length
    omega = math.sqrt(9.81 * 2.0 * math.pi / wave_length)
    field = WaveField.regular(0.05, omega, direction=math.pi / 2, phase=0.3)
    for t in (0.0, 0.7, 1.9):
        loads = wave_loads(field, HULL, (0.0, 0.0, 0.0), AT_REST, t)
        _, a_north = field.acceleration(0.0, 0.0, t, p.draft)
        v_east, v_north = field.velocity(0.0, 0.0, t, p.draft)
        inertia = (p.mass + p.added_mass[1]) * a_north
        # Beam sea: the sway load is the inertia force plus the damping of the water's motion.
        damping = p.linear_damping[1] * v_north + p.quadratic_damping[1] * abs(
            v_north) * v_north + p.crossflow_gain * (p.crossflow_strips + 1) * abs(
            v_north) * v_north
        assert loads.first_order[1] == pytest.approx(inertia + damping, rel=0.01, abs=1e-4)
        assert abs(loads.first_order[0]) < 1e-9 and abs(loads.first_order[2]) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("travel", [0.0, math.pi / 2, 2.5])
def test_a_free_hull_in_long_waves_moves_with_the_water(travel):
    """The hull's own 3-DOF equations (`step_body_velocity`) under the first-order loads: in
    waves 40 hull lengths long its velocity over ground follows the orbital velocity at its
    place (amplitude and phase) within 3 %, the long-wave model's error (k L)^2 ~ 2 % plus the
    sway-yaw coupling of its CG 0.08 m off the origin."""
    from usv_mujoco.vessel.hydrodynamics import HydroCoefficients, step_body_velocity

    p = HULL
    coeffs = HydroCoefficients.from_params(p)
    omega = math.sqrt(9.81 * 2.0 * math.pi / (40.0 * p.hull_length))
    field = WaveField.regular(0.05, omega, direction=travel, phase=0.4)
    dt, x, y, psi, nu = 0.02, 0.0, 0.0, 0.0, AT_REST
    errors, speeds = [], []
    for k in range(1500):
        tau = wave_loads(field, HULL, (x, y, psi), nu, (k + 0.5) * dt).first_order
        nu = step_body_velocity(coeffs, nu, psi, tuple(tau), None, dt)
        c, s = math.cos(psi), math.sin(psi)
        east, north = c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]
        x, y, psi = x + dt * east, y + dt * north, psi + dt * nu[2]
        if k >= 750:  # after the start-up transient (the hull starts at rest, the water not)
            water = field.velocity(x, y, (k + 1) * dt, p.draft)
            errors.append(math.hypot(east - water[0], north - water[1]))
            speeds.append(math.hypot(*water))
    assert max(errors) < 0.03 * max(speeds)


@pytest.mark.parametrize("heading", np.linspace(0.0, 2.0 * math.pi, 9)[:-1])
def test_mean_drift_points_along_the_waves_travel_and_scales_with_amplitude_squared(heading):
    travel = 0.8
    small = WaveField.regular(0.02, 6.0, direction=travel)
    large = WaveField.regular(0.04, 6.0, direction=travel)
    f_small = drift_loads(small, HULL, (0.3, -0.4, heading), 1.3)
    f_large = drift_loads(large, HULL, (0.3, -0.4, heading), 1.3)
    np.testing.assert_allclose(f_large, 4.0 * f_small, rtol=1e-12, atol=0)
    c, s = math.cos(heading), math.sin(heading)
    east, north = c * f_small[0] - s * f_small[1], s * f_small[0] + c * f_small[1]
    along = east * math.cos(travel) + north * math.sin(travel)
    across = -east * math.sin(travel) + north * math.cos(travel)
    assert along > 0 and f_small[2] == 0.0
    if round(4 * ((travel - heading) / (2 * math.pi)) % 1.0, 9) in (0.0, 0.25, 0.5, 0.75):
        assert abs(across) < 1e-12 * along


def test_irregular_drift_averages_to_the_sum_of_the_components_mean_drift():
    sea = SeaState(7, (0.1, 5.0, 3.3), direction=2.0, spreading=1, components=48)
    field = sea.realize(np.random.default_rng(4))
    t = np.arange(0.0, 4000.0, 0.05)
    drift = drift_loads(field, HULL, (0.0, 0.0, 0.5), t)
    mean = sum(drift_loads(WaveField.regular(a, w, d), HULL, AT_REST[:2] + (0.5,), 0.0)
               for a, w, d in zip(field.amplitude, field.omega, field.direction, strict=True))
    np.testing.assert_allclose(drift[:2].mean(axis=1), mean[:2], rtol=0.05,
                               atol=0.02 * np.abs(mean[:2]).max())
    main = np.argmax(np.abs(mean[:2]))
    assert drift[main].std() > 0.1 * abs(mean[main])  # and it varies slowly about it


def test_the_wave_kernels_sums_are_the_sequential_sums_to_round_off():
    """The kernel sums the components in the vector units, in the compiler's order, with its
    own reduced cosines and sines: against the same sums in numpy by the library's cosines,
    sines and spherical Bessel function, within 1e-14 of the sum of the terms' magnitudes
    (8e-16 measured) over an episode's minute, at places and headings all round. (Rounding
    the phase another way, k (x cos(beta) + y sin(beta)), moves the sums by up to |theta|
    1e-16, 1e-13 at an episode's end.)"""
    special = pytest.importorskip("scipy.special")
    field = SeaState(7, (0.15, 2.96, 3.3), spreading=1, components=16).realize(
        np.random.default_rng(3))
    rows = field.rows(HULL.draft)
    hull = wave_hull_record(HULL)
    terms = wave_terms(rows, hull)
    half, y_p, bow = 0.5 * HULL.hull_length, HULL.pontoons.offset, 2.0 * HULL.pontoons.beam
    draws = np.random.default_rng(5).uniform(-1.0, 1.0, (200, 4)) * (60.0, 20.0, 20.0, 4.0)
    for t, x, y, psi in draws:
        t = abs(t)
        c, s = math.cos(psi), math.sin(psi)
        got = np.array(_wave_sums(hull[0], terms, 0, t, (x, y), (c, s)))
        k = rows["k"]  # the phase rounded as the kernel rounds it: k cos(beta) x + ...
        theta = rows["omega"] * t + rows["phase"] - (k * rows["cos"] * x + k * rows["sin"] * y)
        ct, st = np.cos(theta), np.sin(theta)
        cb, sb = rows["cos"] * c + rows["sin"] * s, rows["sin"] * c - rows["cos"] * s
        p, q = k * half * cb, k * y_p * sb
        sinc, j1 = np.sinc(p / math.pi), np.sign(p) * special.spherical_jn(1, np.abs(p))
        cq, sq = np.cos(q), np.sin(q)
        vel, acc, drift = rows["velocity"], rows["acceleration"], rows["drift"]
        gx, gy = bow * cb * np.abs(cb), 2.0 * half * sb * np.abs(sb)
        shares = np.array([
            vel * cb * sinc * cq * ct, vel * sb * sinc * cq * ct, vel * sb * half * j1 * cq * st,
            -acc * cb * sinc * cq * st, -acc * sb * sinc * cq * st, acc * sb * half * j1 * cq * ct,
            acc * cb * y_p * sinc * sq * ct, drift * ct, drift * st, gx * drift * ct,
            gx * drift * st, gy * drift * ct, gy * drift * st])
        assert np.all(np.abs(got - shares.sum(axis=1)) <= 1e-14 * np.abs(shares).sum(axis=1))


def test_bessel_functions_and_ursells_reflection():
    special = pytest.importorskip("scipy.special")
    x = np.geomspace(1e-3, 60.0, 500)
    np.testing.assert_allclose(bessel_i1e(x), special.i1e(x), rtol=1e-6)
    np.testing.assert_allclose(bessel_k1e(x), special.k1e(x), rtol=1e-6)
    r = reflection_coefficient(x)
    exact = math.pi * special.i1(x[:300]) / np.hypot(math.pi * special.i1(x[:300]),
                                                     special.k1(x[:300]))
    np.testing.assert_allclose(r[:300], exact, rtol=1e-6)
    assert np.all(np.diff(r) >= 0) and r[-1] == 1.0 and r[0] == pytest.approx(
        math.pi * 1e-6 / 2, rel=1e-3)


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda: wave_spectrum(9, [1.0, 1.0], [0.5]), "got 9"),
    (lambda: wave_spectrum(3, [-1.0, 8.0], [0.5]), "Hs must be >= 0, got -1.0"),
    (lambda: wave_spectrum(3, [float("nan"), 8.0], [0.5]), "nan"),
    (lambda: wave_spectrum(7, [1.0, 0.8], [0.5]), "['Hs', 'w0', 'gamma']"),
    (lambda: wave_spectrum(3, [1.0, 8.0], [0.5, -0.1]), "-0.1"),
    (lambda: SeaState(3, (-0.5, 8.0)), "-0.5"),
    (lambda: SeaState(3, (0.5, 8.0), components=0), "components must be an integer >= 1, "
                                                     "got 0"),
    (lambda: SeaState(3, (0.5, 8.0), direction=float("nan")), "nan"),
    (lambda: SeaState(12, (0.5, 8.0)), "got 12"),
    (lambda: spreading_function(0.1, 0), "got 0"),
    (lambda: wave_directional_spectrum("JONSWAP", [3.0, 1.5, 3.3], 100, 4.0), "1.75"),
])
def test_bad_settings_are_one_clear_error(call, fragment):
    with pytest.raises(ValueError) as err:
        call()
    assert fragment in str(err.value)
