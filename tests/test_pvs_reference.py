"""The `otter` preset against Fossen's own Otter: PythonVehicleSimulator's five manoeuvres.

The reference (tests/data/otter_reference.json, provenance in tests/data/README.md) is PVS's
6-DOF Otter; its "corrected" variant removes only the payload-force artefact of ``otter.py``.
Every manoeuvre is run with the same thrust per propeller as PVS, and its figures are computed
with the reference's own definitions (`usv_mujoco.vessel.measures`).
"""

from __future__ import annotations

import json
import math
from functools import cache, lru_cache
from pathlib import Path

import numpy as np
import pytest

from usv_mujoco import VesselParams, simulate
from usv_mujoco.vessel.measures import summary_figures

REFERENCE = Path(__file__).resolve().parent / "data" / "otter_reference.json"
OTTER = VesselParams.preset("otter")
KIND = {"A_straight": "straight", "B_turn_25_100": "turn", "C_turn_0_100": "turn",
        "D_stop": "stop", "E_reverse": "straight"}
TOLERANCE = {
    "steady_speed_m_s": 0.03, "steady_surge_m_s": 0.03, "steady_speed_co_m_s": 0.03,
    "steady_yaw_rate_rad_s": 0.03, "turning_diameter_m": 0.03, "turning_diameter_co_m": 0.03,
    "t90_speed_s": 0.03, "t90_yaw_rate_s": 0.03, "stop_distance_m": 0.05,
}
"""Relative tolerances against the corrected variant (the issue's 3% and 5%)."""


@lru_cache(maxsize=1)
def reference() -> dict:
    return json.loads(REFERENCE.read_text())


def figures(key: str, t, x, y, psi, u, v, r, x_co, y_co, u_co, v_co) -> dict[str, float]:
    """Figures at the CG, plus the body origin's steady speed and diameter in turns."""
    out = summary_figures(KIND[key], t, x, y, psi, u, v, r)
    if KIND[key] == "turn":
        co = summary_figures("turn", t, x_co, y_co, psi, u_co, v_co, r)
        out["steady_speed_co_m_s"] = co["steady_speed_m_s"]
        out["turning_diameter_co_m"] = co["turning_diameter_m"]
    return out


@cache
def ours(key: str) -> dict[str, float]:
    manoeuvre = reference()["manoeuvres"][key]
    [(start_s, port, starboard)] = manoeuvre["schedule"]
    assert start_s == 0.0
    moving = manoeuvre["start"].startswith("steady full speed")
    full = OTTER.max_thrust_forward
    traj = simulate(
        OTTER, (port, starboard), manoeuvre["duration_s"], control_timestep=reference()["sample_s"],
        initial_velocity=(OTTER.top_speed, 0.0, 0.0) if moving else (0.0, 0.0, 0.0),
        initial_thrust=(full, full) if moving else (0.0, 0.0),
    )
    assert traj.warnings == {}
    return figures(key, traj.t, traj.x_cg, traj.y_cg, traj.psi, traj.u, traj.v_cg, traj.r,
                   traj.x, traj.y, traj.u, traj.v)


def _variant(key: str, variant: str) -> dict:
    return reference()["manoeuvres"][key]["variants"][variant]


CASES = [(key, name) for key in KIND for name in _variant(key, "corrected")["figures"]
         if name in TOLERANCE]


def test_the_figure_code_reproduces_the_references_own_figures():
    for key in KIND:
        for variant in ("corrected", "published"):
            data = _variant(key, variant)
            s = {k: np.asarray(v) for k, v in data["series"].items()}
            mine = figures(key, s["t"], s["x"], s["y"], s["psi"], s["u"], s["v"], s["r"],
                           s["x_co"], s["y_co"], s["u_co"], s["v_co"])
            for name, value in data["figures"].items():
                assert mine[name] == pytest.approx(value, rel=1e-4, abs=1e-5), (key, name)


@pytest.mark.parametrize(("key", "name"), CASES)
def test_matches_the_corrected_pvs_otter(key, name):
    expected = _variant(key, "corrected")["figures"][name]
    assert ours(key)[name] == pytest.approx(expected, rel=TOLERANCE[name])


def test_the_published_variant_differs_by_its_payload_force_alone():
    """Against PVS as published the 3-DOF Otter is slower, and exactly by the payload force.

    ``otter.py`` rotates the 25 kg payload's weight into the pitched body axes; at the trim
    theta the model settles to, that adds a surge force -m_p g sin(theta) (forward, theta < 0)
    that a 3-DOF model, which has no pitch, cannot carry. Steady straight-line speeds with that
    force added to the thrust are PVS's published ones.
    """
    payload_weight = 25.0 * 9.81
    for key in ("A_straight", "E_reverse"):
        published = _variant(key, "published")
        pitch = math.radians(np.mean(published["series"]["pitch_deg"][-100:]))
        [(_, port, starboard)] = reference()["manoeuvres"][key]["schedule"]
        drift = -payload_weight * math.sin(pitch)
        speed = (port + starboard + drift) / OTTER.linear_damping[0]
        assert abs(speed) == pytest.approx(published["figures"]["steady_speed_m_s"], rel=2e-3)
        ours_speed = ours(key)["steady_speed_m_s"]
        assert abs(ours_speed - published["figures"]["steady_speed_m_s"]) > 0.03 * ours_speed
    # With zero thrust the published boat never stops: it creeps at drift / X_u.
    stop = _variant("D_stop", "published")["figures"]
    assert stop["final_speed_m_s"] == pytest.approx(0.0826, abs=1e-3)
    assert ours("D_stop")["final_speed_m_s"] < 1e-3
