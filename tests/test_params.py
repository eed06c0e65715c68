"""VesselParams: presets, validation, dotted-path replacement."""

import dataclasses
import math

import pytest

from usv_mujoco import VesselParams, replace
from usv_mujoco.vessel.params import PAPER_SCALE, froude_scale


def test_otter_matches_published_coefficients():
    otter = VesselParams.preset("otter")
    assert otter.mass == 80.0
    # Added mass from the 55 kg hull, as Fossen's otter.py computes it.
    assert otter.added_mass[0] == pytest.approx(0.1 * 55.0)
    assert otter.added_mass[1] == pytest.approx(1.5 * 55.0)
    assert otter.added_mass[2] == pytest.approx(1.7 * 55.0 * (0.25 * 2.0) ** 2)
    assert otter.linear_damping[0] == pytest.approx(24.4 * 9.81 / (6 * 0.5144))
    # Sway and yaw time constants of 1 s.
    m = otter.inertia_matrix_diagonal
    assert m[1] / otter.linear_damping[1] == pytest.approx(1.0)
    assert m[2] / otter.linear_damping[2] == pytest.approx(1.0)
    assert otter.thruster_lever_arm == 0.395
    assert otter.top_speed == pytest.approx(3.09, rel=0.10)


def test_paper_is_froude_scaled_otter():
    paper, otter = VesselParams.preset("paper"), VesselParams.preset("otter")
    lam = PAPER_SCALE
    assert lam == 2.0
    assert paper.hull_radius == 0.5
    assert paper.mass == pytest.approx(otter.mass / lam**3)
    assert paper.yaw_inertia == pytest.approx(otter.yaw_inertia / lam**5)
    # Froude similarity: speeds scale with sqrt(lambda), time constants too.
    assert paper.top_speed == pytest.approx(otter.top_speed / math.sqrt(lam))
    sway_time_constant = paper.inertia_matrix_diagonal[1] / paper.linear_damping[1]
    assert sway_time_constant == pytest.approx(1.0 / math.sqrt(lam))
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
    assert "added_mass.sway" in VesselParams.paths()


def test_froude_scale_round_trip():
    otter = VesselParams.preset("otter")
    back = froude_scale(froude_scale(otter, 2.0), 0.5)
    for path in VesselParams.paths():
        value, expected = back.get(path), otter.get(path)
        assert value == pytest.approx(expected), path
    with pytest.raises(ValueError, match="scale"):
        froude_scale(otter, 0.0)
