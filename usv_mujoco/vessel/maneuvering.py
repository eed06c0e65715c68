"""Standard maneuvering trials on calm water: top speed, turning circle, crash stop, zig-zag;
and a course-keeping straight run in wind (`straight_run`: drift angle and speed loss).

Each figure is simulated with `simulate` from the vessel's own top speed, so a changed
coefficient moves the figures a naval architect would look at first. Used by the maneuvering
sensitivity study (``usv-mujoco sweep --study maneuvering``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import mujoco
import numpy as np

from usv_mujoco.vessel.autopilot import Autopilot
from usv_mujoco.vessel.coupling import VesselDynamics, set_planar_state
from usv_mujoco.vessel.measures import kasa_diameter
from usv_mujoco.vessel.model import build_model
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.simulate import Trajectory, simulate
from usv_mujoco.vessel.wind import WindField

RUDDER_THRUST_FRACTION = 0.0
"""The thrust-differential "rudder" hard over: one thruster at full forward thrust, the other
at this fraction of it (stopped). Used by the turning circle and the zig-zag."""
ZIGZAG_SWITCH_DEG = 10.0
"""Heading deviation at which the zig-zag rudder is reversed (deg)."""
STOP_SPEED_M_S = 0.05
"""Crash stop: the vessel counts as stopped below this speed over ground (m/s)."""
MANEUVER_TIMESTEP_S = 0.01
"""Command and sampling step of the maneuvers (s): the MJCF physics step, so the zig-zag
switches within 0.01 s of reaching its heading."""
_FIRST_DURATION_S = 10.0
_MAX_DURATION_S = 640.0


@dataclasses.dataclass(frozen=True)
class ManeuveringFigures:
    """Standard maneuvering figures of one vessel on calm water; None where undefined."""

    top_speed_m_s: float | None
    """Steady surge speed, both thrusters full forward, from rest (m/s); None if never steady."""
    turning_diameter_m: float | None
    """Steady turning circle of the body origin, from top speed with the rudder hard over: the
    least-squares circle through its path over the last full turn of two (m)."""
    stopping_distance_m: float | None
    """Crash stop: distance over ground from top speed, both thrusters full reverse, until
    speed < 0.05 m/s (m)."""
    zigzag_overshoot_deg: float | None
    """First overshoot of a 10/10 zig-zag from top speed: rudder hard to port, reversed when the
    heading has turned 10 deg, peak heading beyond 10 deg (deg); None if not checked."""


def maneuvering_figures(params: VesselParams) -> ManeuveringFigures:
    """The four maneuvering figures of ``params``, all simulated with `simulate`."""
    full, reverse = params.max_thrust_forward, params.max_thrust_reverse
    rudder = RUDDER_THRUST_FRACTION * full
    top = _simulate_until(params, (full, full), (0.0, 0.0, 0.0), _steady_surge)
    if top is None:
        return ManeuveringFigures(None, None, None, None)
    speed = float(top.u[-1])
    approach = (speed, 0.0, 0.0)

    turn = _simulate_until(params, (rudder, full), approach,
                           lambda tr: tr.psi[-1] - tr.psi[0] >= 4 * math.pi)
    diameter = None
    if turn is not None:
        last = turn.psi >= turn.psi[-1] - 2 * math.pi
        diameter = kasa_diameter(turn.x[last], turn.y[last])

    stop = _simulate_until(params, (-reverse, -reverse), approach,
                           lambda tr: bool(np.any(tr.speed < STOP_SPEED_M_S)))
    distance = None if stop is None else _stopping_distance(stop)
    return ManeuveringFigures(speed, diameter, distance,
                              _zigzag_overshoot(params, approach, (rudder, full), (full, rudder)))


def _simulate_until(
    params: VesselParams,
    thrust: tuple[float, float],
    initial_velocity: tuple[float, float, float],
    done: Callable[[Trajectory], bool],
) -> Trajectory | None:
    """Simulate from 10 s on, doubling the duration until ``done`` (None after 640 s); a run
    that starts moving starts with both thrusters at full forward thrust."""
    duration = _FIRST_DURATION_S
    while duration <= _MAX_DURATION_S:
        trajectory = simulate(params, thrust, duration, control_timestep=MANEUVER_TIMESTEP_S,
                              initial_velocity=initial_velocity,
                              initial_thrust=_approach_thrust(params, initial_velocity))
        if done(trajectory):
            return trajectory
        duration *= 2
    return None


def _approach_thrust(params: VesselParams,
                     initial_velocity: tuple[float, float, float]) -> tuple[float, float]:
    full = params.max_thrust_forward
    return (full, full) if any(initial_velocity) else (0.0, 0.0)


def _stopping_distance(stop: Trajectory) -> float:
    """Distance over ground until the speed first drops below `STOP_SPEED_M_S` (m)."""
    k = int(np.argmax(stop.speed < STOP_SPEED_M_S))
    if k == 0:
        return 0.0
    steps = np.hypot(np.diff(stop.x[: k + 1]), np.diff(stop.y[: k + 1]))
    s0, s1 = stop.speed[k - 1], stop.speed[k]
    fraction = (s0 - STOP_SPEED_M_S) / (s0 - s1)  # the crossing, inside the last step
    return float(steps[:-1].sum() + fraction * steps[-1])


def _steady_surge(trajectory: Trajectory) -> bool:
    """The surge speed changed by less than 1e-4 of itself over the last 10% of the run."""
    tail = trajectory.u[-max(2, len(trajectory.u) // 10):]
    return float(np.ptp(tail)) <= 1e-4 * abs(float(tail[-1]))


def _zigzag_overshoot(
    params: VesselParams,
    approach: tuple[float, float, float],
    to_port: tuple[float, float],
    to_starboard: tuple[float, float],
) -> float | None:
    """First 10/10 zig-zag overshoot (deg): re-simulates with the rudder reversed at the switch."""
    switch = math.radians(ZIGZAG_SWITCH_DEG)
    duration = 4 * _FIRST_DURATION_S
    n = round(duration / MANEUVER_TIMESTEP_S)
    full = _approach_thrust(params, approach)
    first = simulate(params, to_port, duration, control_timestep=MANEUVER_TIMESTEP_S,
                     initial_velocity=approach, initial_thrust=full)
    reached = np.nonzero(first.psi - first.psi[0] >= switch)[0]
    if len(reached) == 0:
        return None
    k = int(reached[0])  # the rudder is reversed for the command that follows sample k
    commands = np.array([to_port] * k + [to_starboard] * (n - k), dtype=float)
    second = simulate(params, commands, duration, control_timestep=MANEUVER_TIMESTEP_S,
                      initial_velocity=approach, initial_thrust=full)
    deviation = second.psi[k:] - second.psi[0]
    peak = int(np.argmax(deviation))
    if peak == len(deviation) - 1:  # still turning to port at the end: the turn was not checked
        return None
    return math.degrees(float(deviation[peak])) - ZIGZAG_SWITCH_DEG


@dataclasses.dataclass(frozen=True)
class StraightRun:
    """A course-keeping straight run at full speed: what a wind does to it."""

    drift_angle_deg: float
    """Mean drift (sideslip) angle atan2(v, u) of the velocity over ground in the body frame
    over the run's second half (deg, positive towards port): in a wind from port it is
    negative, the autopilot crabbing the bow into the wind to keep the course."""
    speed_m_s: float
    """Mean speed over ground over the run's second half (m/s)."""
    speed_loss: float
    """1 - speed / the same run's in calm air (-)."""


STRAIGHT_RUN_S = 60.0
"""Duration of `straight_run` (s): the second half is past the start-up."""
STRAIGHT_RUN_COURSE = math.pi / 2
"""Default course of `straight_run` (rad, world, counter-clockwise from east): north, the
scenes' route, so a wind blowing east (direction 0) is abeam from port."""


def straight_run(params: VesselParams, wind: WindField | None = None,
                 course: float = STRAIGHT_RUN_COURSE, seed: int = 0) -> StraightRun:
    """A straight run on ``course`` (rad, world; `STRAIGHT_RUN_COURSE`) commanded at
    the vessel's top speed through the suite's autopilot (`usv_mujoco.vessel.autopilot`, which
    keeps the course over ground by crabbing), for `STRAIGHT_RUN_S` seconds at the scenes'
    0.2 s control step, in ``wind`` (a `usv_mujoco.vessel.wind.WindField`, its gusts from
    ``seed``; None: calm), against the same run in calm air."""
    calm = _course_keeping(params, None, course, seed)
    run = calm if wind is None else _course_keeping(params, wind, course, seed)
    return StraightRun(run[0], run[1], 1.0 - run[1] / calm[1])


def _course_keeping(params: VesselParams, wind: WindField | None, course: float,
                    seed: int) -> tuple[float, float]:
    """(drift angle deg, speed m/s) over the second half of one `straight_run`."""
    dt, n_sub = 0.2, 5
    model = build_model(params, physics_timestep=dt / n_sub)
    data = mujoco.MjData(model)
    dynamics = VesselDynamics(model, data, params)
    if wind is not None:
        realization = wind.realize(np.random.default_rng(seed))
        dynamics.weather.set(0, realization.mean_velocity, realization.gust_rows())
    set_planar_state(data, dynamics.index, (0.0, 0.0, course))
    mujoco.mj_forward(model, data)
    pilot, speed = Autopilot(params), params.top_speed
    drifts, speeds = [], []
    steps = round(STRAIGHT_RUN_S / dt)
    for k in range(steps):
        x, y, psi, u, v, r, *_ = dynamics.state()
        dynamics.command_thrust(*pilot.command(course, speed, psi, (u, v, r), dt))
        dynamics.step(n_sub)
        if k >= steps // 2:
            drifts.append(math.atan2(v, u))
            speeds.append(math.hypot(u, v))
    return math.degrees(float(np.mean(drifts))), float(np.mean(speeds))
