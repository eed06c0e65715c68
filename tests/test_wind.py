"""Wind: Blendermann's coefficients against MSS run in Octave, loads from the relative wind, the
Otter's windage, the NORSOK gust field.

The reference (tests/data/mss_reference.json, provenance in tests/data/README.md) is MSS's
``blendermann94.m`` for all 17 vessel types over 0-180 deg, for two windage sets.
"""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from usv_mujoco.vessel.exposure import (
    AIR_DENSITY_KG_M3,
    BLENDERMANN_TYPES,
    BlendermannCoefficients,
    Windage,
    blendermann_type,
)
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.wind import (
    WindField,
    blendermann94,
    norsok_wind_spectrum,
    relative_wind,
    wind_loads,
)

REFERENCE = Path(__file__).resolve().parent / "data" / "mss_reference.json"
RTOL = 1e-9
"""The issue's tolerance against MSS (the port agrees to the last bit or two)."""


@cache
def reference() -> dict:
    return json.loads(REFERENCE.read_text())


def _case_id(case: dict) -> str:
    return f"type{case['vessel_no']}-Loa{case['Loa']:g}"


@pytest.mark.parametrize("case", reference()["blendermann94"], ids=_case_id)
def test_blendermann94_matches_mss(case):
    out = blendermann94(np.array(case["gamma_r"]), case["V_r"], case["AFw"], case["ALw"],
                        case["sH"], case["sL"], case["Loa"], case["vessel_no"])
    for name in ("CX", "CY", "CK", "CN"):
        np.testing.assert_allclose(getattr(out, name), case[name], rtol=RTOL, atol=0,
                                   err_msg=name)
    for row, name in enumerate(("tau_X", "tau_Y", "tau_N")):
        np.testing.assert_allclose(out.tau_w[row], case[name], rtol=RTOL, atol=0,
                                   err_msg=name)


def test_reference_covers_all_17_types_over_0_to_180_deg():
    cases = reference()["blendermann94"]
    assert sorted({c["vessel_no"] for c in cases}) == list(range(1, 18))
    for case in cases:
        assert case["gamma_r"][0] == 0.0 and case["gamma_r"][-1] == pytest.approx(math.pi)


def test_scalar_angle_and_explicit_coefficients_agree_with_the_table():
    gammas = np.linspace(0.0, math.pi, 7)
    table = blendermann94(gammas, 10.0, 0.35, 0.58, 0.23, 0.05, 2.0, 14)
    explicit = BlendermannCoefficients("mine", 0.90, 0.55, 0.60, 0.60, 1.1)
    for i, gamma in enumerate(gammas):
        one = blendermann94(gamma, 10.0, 0.35, 0.58, 0.23, 0.05, 2.0, explicit)
        assert one.tau_w.shape == (3,)
        np.testing.assert_array_equal(one.tau_w, table.tau_w[:, i])
        assert float(one.CN) == table.CN[i]
    assert blendermann_type("speed boat") is BLENDERMANN_TYPES[13] is blendermann_type(14)


def test_steady_beam_wind_on_a_hull_at_rest_gives_blendermanns_sway_force_and_yaw_moment():
    windage = Windage(0.35, 0.58, 0.23, 0.12, 2.0)
    speed = 8.0
    c = windage.coefficients
    q = 0.5 * AIR_DENSITY_KG_M3 * speed**2
    # Blendermann at gamma = 90 deg: CY = CDt, CN = (sL / Loa) CY (Fossen's y to starboard).
    y_fossen = q * windage.lateral_area * c.CDt
    n_fossen = q * windage.lateral_area * windage.length_overall * (0.12 / 2.0) * c.CDt
    for psi in (0.0, 1.1):
        # Wind from port: it blows towards the hull's starboard side (-y in the body frame).
        to_starboard = (math.sin(psi) * speed, -math.cos(psi) * speed)
        X, Y, N = wind_loads(windage, to_starboard, psi, 0.0, 0.0)
        assert Y == pytest.approx(-y_fossen, rel=1e-12)
        assert N == pytest.approx(-n_fossen, rel=1e-12)
        assert abs(X) < 1e-12 * y_fossen
        # From starboard: the mirror image.
        X2, Y2, N2 = wind_loads(windage, (-to_starboard[0], -to_starboard[1]), psi, 0.0, 0.0)
        assert (Y2, N2) == pytest.approx((y_fossen, n_fossen), rel=1e-12)
        ref = blendermann94(math.pi / 2, speed, 0.35, 0.58, 0.23, 0.12, 2.0, c).tau_w
        assert (Y, N) == pytest.approx((-ref[1], -ref[2]), rel=1e-12)


def test_loads_come_from_the_relative_wind():
    windage = VesselParams.preset("paper").windage
    # A hull at 1.5 m/s in still air meets a 1.5 m/s head wind: pure drag, CX = -CDl_bow.
    X, Y, N = wind_loads(windage, (0.0, 0.0), 0.7, 1.5, 0.0)
    drag = 0.5 * AIR_DENSITY_KG_M3 * 1.5**2 * windage.frontal_area * windage.coefficients.CDl_bow
    assert X == pytest.approx(-drag, rel=1e-12) and Y == 0.0 and N == 0.0
    # The same hull drifting with a following wind at its own speed feels none.
    assert np.all(wind_loads(windage, (1.5 * math.cos(0.7), 1.5 * math.sin(0.7)), 0.7, 1.5,
                             0.0) == 0.0)
    speed, gamma = relative_wind((3.0, 4.0), 0.0, 0.0, 0.0)
    assert speed == 5.0 and gamma == pytest.approx(math.atan2(-4.0, -3.0))


def test_loads_broadcast_over_environments_and_mirror_in_gamma():
    windage = VesselParams.preset("otter").windage
    psi = np.linspace(-math.pi, math.pi, 13)
    loads = wind_loads(windage, (6.0, 0.0), psi, 0.0, 0.0)
    assert loads.shape == (3, 13)
    mirrored = wind_loads(windage, (6.0, 0.0), -psi, 0.0, 0.0)
    np.testing.assert_allclose(mirrored, loads * np.array([[1.0], [-1.0], [-1.0]]), rtol=1e-12,
                               atol=1e-12)


def test_otter_windage_is_traced_and_froude_scaled_for_the_paper_boat():
    otter, paper = VesselParams.preset("otter").windage, VesselParams.preset("paper").windage
    # Pontoons 2.0 x 0.13 and 2 x 0.25 x 0.13, housing 1.10 / 1.08 x 0.19, frame 0.70 / 0.50
    # x 0.55 at solidity 0.3 (otter_windage's docstring).
    assert otter.lateral_area == pytest.approx(0.26 + 0.209 + 0.1155, rel=1e-12)
    assert otter.frontal_area == pytest.approx(0.065 + 0.2052 + 0.0825, rel=1e-12)
    assert otter.centroid_height == pytest.approx(
        (0.26 * 0.065 + 0.209 * 0.225 + 0.1155 * 0.595) / 0.5845, rel=1e-12)
    assert otter.length_overall == 2.0 and otter.centroid_forward == 0.0
    assert paper.lateral_area == pytest.approx(otter.lateral_area / 4, rel=1e-15)
    assert paper.frontal_area == pytest.approx(otter.frontal_area / 4, rel=1e-15)
    assert paper.centroid_height == pytest.approx(otter.centroid_height / 2, rel=1e-15)
    assert paper.length_overall == 1.0


def test_norsok_spectrum_and_a_seeded_gust_field():
    assert norsok_wind_spectrum(0.0, 10.0) == pytest.approx(320.0)
    assert norsok_wind_spectrum([0.0], 20.0, 40.0)[0] == pytest.approx(320.0 * 4 * 4**0.45)
    field = WindField(8.0, direction=2.0, gust_components=40)
    a, b = field.realize(np.random.default_rng(3)), field.realize(np.random.default_rng(3))
    np.testing.assert_array_equal(a.phases, b.phases)
    t = np.arange(0.0, 20000.0, 0.5)
    speed = a.speed(t)
    low, high = field.gust_band
    f = np.linspace(low, high, 20001)
    variance = np.trapezoid(norsok_wind_spectrum(f, 8.0), f)
    assert speed.mean() == pytest.approx(8.0, abs=0.05)
    assert speed.var() == pytest.approx(variance, rel=0.05)
    east, north = a.velocity(t[:5])
    np.testing.assert_allclose(np.arctan2(north, east), 2.0, rtol=1e-12)
    steady = WindField(3.0, 0.5, gust_components=0).realize(np.random.default_rng(0))
    assert np.all(steady.speed(t[:10]) == 3.0)


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda: WindField(-1.0), "-1.0"),
    (lambda: WindField(float("nan")), "nan"),
    (lambda: WindField(5.0, gust_components=-2), "-2"),
    (lambda: blendermann94(0.3, -2.0, 1, 1, 0, 0, 1, 3), "-2.0"),
    (lambda: blendermann94(float("nan"), 2.0, 1, 1, 0, 0, 1, 3), "nan"),
    (lambda: blendermann94(0.3, 2.0, 1, 1, 0, 0, 1, 18), "1..17, got 18"),
    (lambda: blendermann_type("yacht"), "'yacht'"),
    (lambda: Windage(0.0, 1.0, 0.1, 0.0, 1.0), "frontal_area must be > 0, got 0.0"),
    (lambda: norsok_wind_spectrum(0.1, -3.0), "-3.0"),
])
def test_bad_settings_are_one_clear_error(call, fragment):
    with pytest.raises(ValueError) as err:
        call()
    assert fragment in str(err.value)
