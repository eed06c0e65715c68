"""VesselParams: presets, validation, dotted-path replacement."""

import dataclasses
import math

import numpy as np
import pytest

from usv_mujoco import VesselParams, replace
from usv_mujoco.vessel.params import PAPER_SCALE, froude_scale, hoerner_drag_coefficient


def test_otter_is_pvs_otter_reduced_to_3dof():
    """The numbers of Fossen's otter.py and gnc.py, as the reference README lists them."""
    otter = VesselParams.preset("otter")
    assert otter.mass == 80.0
    assert otter.cg_x == pytest.approx(0.153125)
    assert otter.yaw_inertia == pytest.approx(15.1021, abs=1e-4)  # otter.py's Ig[2,2]
    assert otter.yaw_inertia_origin == pytest.approx(16.9779, abs=1e-4)  # PVS's MRB[5,5]
    assert otter.added_mass == pytest.approx((5.5, 82.5, 25.6736), abs=1e-4)
    # PVS's M = MRB + MA, surge/sway/yaw block at the CO, M[1,2] = m x_g.
    np.testing.assert_allclose(
        otter.mass_matrix, [[85.5, 0, 0], [0, 162.5, 12.25], [0, 12.25, 42.6515]], atol=1e-4)
    assert otter.linear_damping == pytest.approx((77.5544, 162.5, 42.6515), abs=1e-4)
    assert otter.quadratic_damping == pytest.approx((0.0, 0.0, 426.5145), abs=1e-4)
    assert otter.draft == pytest.approx(0.19512, abs=1e-5)
    assert otter.crossflow_drag_coefficient == pytest.approx(1.00418, abs=1e-5)
    # Pure sway and pure yaw cross-flow drag of gnc.crossFlowDrag: -211.0845 |v|v, -60.8124 |r|r.
    points = otter.crossflow_points
    assert len(points) == 21
    assert otter.crossflow_gain * len(points) == pytest.approx(211.0845, abs=1e-3)
    assert otter.yaw_quadratic_damping - 426.5145 == pytest.approx(60.8124, abs=1e-3)
    assert otter.propeller_coefficients == (0.01108, 0.006445)
    assert (otter.max_thrust_forward, otter.max_thrust_reverse) == pytest.approx(
        (119.682, 66.708))
    assert otter.thruster_lever_arm == 0.395 and otter.thruster_time_constant == 0.1
    assert otter.top_speed == pytest.approx(3.0864, abs=1e-4)


def test_hoerner_curve_interpolates_and_holds_its_ends():
    assert hoerner_drag_coefficient(0.25, 0.19512195121951217) == pytest.approx(1.004184, 1e-6)
    assert hoerner_drag_coefficient(1.0, 100.0) == pytest.approx(1.9661)
    assert hoerner_drag_coefficient(100.0, 1.0) == pytest.approx(0.5593)


def test_paper_is_froude_scaled_otter():
    paper, otter = VesselParams.preset("paper"), VesselParams.preset("otter")
    lam = PAPER_SCALE
    assert lam == 2.0
    assert paper.hull_radius == 0.5
    assert paper.mass == pytest.approx(otter.mass / lam**3)
    assert paper.yaw_inertia == pytest.approx(otter.yaw_inertia / lam**5)
    assert paper.cg_x == pytest.approx(otter.cg_x / lam)
    assert paper.hull_length == pytest.approx(otter.hull_length / lam)
    # Froude similarity: speeds scale with sqrt(lambda), time constants too.
    assert paper.top_speed == pytest.approx(otter.top_speed / math.sqrt(lam))
    sway_time_constant = paper.mass_matrix[1][1] / paper.linear_damping[1]
    assert sway_time_constant == pytest.approx(1.0 / math.sqrt(lam))
    # Forces scale with lambda^3: the cross-flow drag of the same Froude-scaled motion too.
    assert paper.crossflow_gain * lam**2 == pytest.approx(otter.crossflow_gain)
    assert paper.top_speed > 1.0, "must exceed the 1 m/s cruise speed of the scenes"
    assert VesselParams.preset() == paper


def test_unknown_preset_lists_valid_ones():
    with pytest.raises(ValueError, match=r"'tanker'.*otter.*paper"):
        VesselParams.preset("tanker")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mass", -1.0, "mass"),
        ("mass", float("nan"), "mass"),
        ("yaw_inertia", 0.0, "yaw_inertia"),
        ("added_mass", (1.0, 2.0), "added_mass"),
        ("linear_damping", (1.0, -2.0, 3.0), "linear_damping.sway"),
        ("quadratic_damping", (1.0, 2.0, float("inf")), "quadratic_damping.yaw"),
        ("max_thrust_reverse", -3.0, "max_thrust_reverse"),
        ("thruster_time_constant", 0.0, "thruster_time_constant"),
        ("hull_radius", "big", "hull_radius"),
        ("hull_length", -2.0, "hull_length"),
        ("draft", 0.0, "draft"),
        ("crossflow_drag_coefficient", float("nan"), "crossflow_drag_coefficient"),
        ("crossflow_drag_coefficient", -1.0, "crossflow_drag_coefficient"),
        ("crossflow_strips", 0, "crossflow_strips"),
        ("crossflow_strips", 20.5, "crossflow_strips"),
        ("crossflow_strips", True, "crossflow_strips"),
        ("cg_x", 0.6, "cg_x.*outside the hull"),
        ("cg_x", -0.5, "cg_x.*outside the hull"),
        ("water_density", 0.0, "water_density"),
        ("propeller_coefficients", (1.0, -1.0), "propeller_coefficients"),
        ("propeller_coefficients", (1.0,), "propeller_coefficients"),
        ("added_mass_sway_yaw", 50.0, "positive definite.*added_mass_sway_yaw"),
        ("mass", True, "mass"),
    ],
)
def test_invalid_values_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(VesselParams.preset(), **{field: value})


def test_dotted_path_replace_changes_one_coefficient():
    base = VesselParams.preset()
    changed = base.replace({"linear_damping.sway": 50.0, "mass": 12.0})
    assert changed.linear_damping == (base.linear_damping[0], 50.0, base.linear_damping[2])
    assert changed.mass == 12.0
    assert base.linear_damping[1] != 50.0, "the original is unchanged"
    assert changed.get("linear_damping.sway") == 50.0
    assert replace(base, hull_radius=0.6).hull_radius == 0.6
    assert base.replace(added_mass=(0, 0, 0)).added_mass == (0.0, 0.0, 0.0)


def test_unknown_path_lists_valid_paths():
    with pytest.raises(ValueError, match=r"'linear_damping\.heave'.*linear_damping\.sway"):
        VesselParams.preset().replace({"linear_damping.heave": 1.0})
    paths = VesselParams.paths()
    assert {"added_mass.sway", "cg_x", "draft", "crossflow_drag_coefficient"} <= set(paths)
    assert "crossflow_strips" not in paths and "propeller_coefficients" not in paths


def test_froude_scale_round_trip():
    otter = VesselParams.preset("otter")
    back = froude_scale(froude_scale(otter, 2.0), 0.5)
    for path in VesselParams.paths():
        value, expected = back.get(path), otter.get(path)
        assert value == pytest.approx(expected), path
    assert back.propeller_coefficients == pytest.approx(otter.propeller_coefficients)
    with pytest.raises(ValueError, match="scale"):
        froude_scale(otter, 0.0)
