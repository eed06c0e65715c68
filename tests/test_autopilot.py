"""The course and speed autopilot, closed around the MuJoCo vessel."""

import math

import mujoco
import pytest

from usv_mujoco import VesselParams
from usv_mujoco.vessel.autopilot import Autopilot, AutopilotGains, wrap_angle
from usv_mujoco.vessel.coupling import VesselDynamics, set_planar_state
from usv_mujoco.vessel.model import build_model


def run(preset, course, speed, seconds, current=(0.0, 0.0), heading=math.pi / 2):
    params = VesselParams.preset(preset)
    model = build_model(params)
    data = mujoco.MjData(model)
    dynamics = VesselDynamics(model, data, params, current)
    set_planar_state(data, dynamics.index, (0.0, 0.0, heading))
    pilot = Autopilot(params)
    track = []
    for _ in range(round(seconds / 0.1)):
        x, y, psi = dynamics.pose()
        dynamics.command_thrust(*pilot.command(course, speed, psi, dynamics.body_velocity(), 0.1))
        dynamics.step(10)
        x1, y1, psi1 = dynamics.pose()
        track.append((math.atan2(y1 - y, x1 - x), math.hypot(x1 - x, y1 - y) / 0.1, psi1))
    return track


@pytest.mark.parametrize("preset", ["paper", "otter"])
def test_turns_to_course_and_holds_speed(preset):
    track = run(preset, course=0.0, speed=1.0, seconds=15.0)
    course, speed, _ = track[-1]
    assert abs(wrap_angle(course)) < math.radians(2.0)
    assert speed == pytest.approx(1.0, abs=0.03)
    overshoot = max(-min(c for c, _, _ in track), 0.0)
    assert overshoot < math.radians(12.0)


def test_tracks_course_over_ground_in_a_cross_current():
    track = run("paper", course=0.0, speed=1.0, seconds=20.0, current=(0.0, -0.3))
    course, _, heading = track[-1]
    assert abs(wrap_angle(course)) < math.radians(2.0)
    assert heading > math.radians(8.0), "it crabs into the current"


def test_thrust_commands_respect_limits():
    params = VesselParams.preset("paper")
    pilot = Autopilot(params)
    t_port, t_stbd = pilot.command(0.75 * math.pi, 5.0, 0.0, (0.0, 0.0, 0.0), 0.1)
    for t in (t_port, t_stbd):
        assert -params.max_thrust_reverse <= t <= params.max_thrust_forward
    assert t_stbd > t_port, "a turn to port pushes with the starboard thruster"


def test_gains_are_validated():
    with pytest.raises(ValueError, match="heading_bandwidth_rad_s"):
        AutopilotGains(heading_bandwidth_rad_s=-1.0)


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi / 4) == pytest.approx(-math.pi / 4)
