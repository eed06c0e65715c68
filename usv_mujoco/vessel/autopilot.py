"""Course and speed autopilot: turns a commanded course over ground and speed into two thrusts.

Heading: a cascade. The outer loop asks for a yaw rate ``r_ref = w / (2 zeta) e_psi``, limited
to what the thrusters can sustain; the inner loop ``N = M_33 2 zeta w (r_ref - r) + D(r_ref)
r_ref`` feeds the yaw damping of a pure turn forward (linear, quadratic and cross-flow).
Unsaturated, the closed-loop heading dynamics have natural frequency w and damping ratio zeta;
saturated, the rate limit keeps turns from overshooting much.
The Munk moment is not fed forward: it needs the velocity through the water, which the
autopilot does not know in a current, and fed from the velocity over ground it biases the heading.
Course over ground differs from heading by the crab angle (sway, current); the heading
reference is the commanded course less a low-pass filtered measured crab angle, so that the
vessel tracks its commanded course in a steady current.
Speed: feed-forward of the steady-state drag at the commanded speed through the water plus a
proportional-integral term on the surge speed error. The commanded speed is scaled by
``max(cos e_psi, 0)`` so that the vessel turns before it accelerates.
Allocation: ``T_port = T / 2 - N / (2 l)``, ``T_stbd = T / 2 + N / (2 l)``; when a thruster would
saturate, the yaw moment is kept and the surge force is reduced first.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from usv_mujoco.vessel.native import kernel_record
from usv_mujoco.vessel.params import VesselParams


@dataclasses.dataclass(frozen=True)
class AutopilotGains:
    """Tuning of the heading and speed loops."""

    heading_bandwidth_rad_s: float = 2.0
    """Natural frequency w of the closed-loop heading dynamics (rad/s)."""
    heading_damping_ratio: float = 1.0
    """Damping ratio zeta of the closed-loop heading dynamics."""
    speed_time_constant_s: float = 0.5
    """Time constant of the proportional speed loop (s)."""
    speed_integral_time_s: float = 4.0
    """Integral time of the speed loop (s); compensates drag-model error."""
    max_yaw_rate_fraction: float = 0.8
    """Yaw-rate limit as a fraction of the steady rate under full differential thrust."""
    crab_filter_time_s: float = 1.0
    """Time constant of the crab-angle low-pass filter (s)."""
    crab_min_speed_m_s: float = 0.2
    """Below this speed over ground the crab angle is not updated (m/s)."""
    max_crab_rad: float = math.radians(40.0)
    """Largest crab-angle correction applied to the heading reference (rad)."""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"AutopilotGains.{field.name} must be > 0, got {value!r}")


PILOT = np.dtype([
    ("bandwidth", "f8"), ("damping_ratio", "f8"), ("speed_time_constant", "f8"),
    ("integral_time", "f8"), ("max_yaw_rate", "f8"), ("crab_filter_time", "f8"),
    ("crab_min_speed", "f8"), ("max_crab", "f8"), ("m11", "f8"), ("m33", "f8"),
    ("d_u", "f8"), ("q_u", "f8"), ("d_r", "f8"), ("q_r_turn", "f8"),
    ("max_thrust_forward", "f8"), ("max_thrust_reverse", "f8"), ("lever_arm", "f8"),
])
"""An autopilot for the kernels: the `AutopilotGains`, the yaw-rate limit (rad/s), and what it
knows of its vessel (M_11, M_33, surge and yaw damping of a pure turn, thrust limits, lever)."""


def pilot_record(params: VesselParams, gains: AutopilotGains | None = None) -> np.ndarray:
    """The `PILOT` record (shape (1,)) of an autopilot for ``params``."""
    g = gains or AutopilotGains()
    full_moment = params.thruster_lever_arm * (params.max_thrust_forward
                                               + params.max_thrust_reverse)
    return kernel_record(
        PILOT, bandwidth=g.heading_bandwidth_rad_s, damping_ratio=g.heading_damping_ratio,
        speed_time_constant=g.speed_time_constant_s, integral_time=g.speed_integral_time_s,
        max_yaw_rate=g.max_yaw_rate_fraction * params.steady_yaw_rate(full_moment),
        crab_filter_time=g.crab_filter_time_s, crab_min_speed=g.crab_min_speed_m_s,
        max_crab=g.max_crab_rad, m11=params.mass_matrix[0][0], m33=params.mass_matrix[2][2],
        d_u=params.linear_damping[0], q_u=params.quadratic_damping[0],
        d_r=params.linear_damping[2], q_r_turn=params.yaw_quadratic_damping,
        max_thrust_forward=params.max_thrust_forward,
        max_thrust_reverse=params.max_thrust_reverse, lever_arm=params.thruster_lever_arm)


@njit(cache=True)
def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi) (rad)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def allocate(pilot, force: float, moment: float) -> tuple[float, float, bool]:
    """Split surge force (N) and yaw moment (N m) over the thrusters, keeping the moment first:
    (T_port, T_stbd, saturated)."""
    hi, lo = pilot.max_thrust_forward, -pilot.max_thrust_reverse
    wanted = moment / (2.0 * pilot.lever_arm)
    half_diff = min(max(wanted, 0.5 * (lo - hi)), 0.5 * (hi - lo))
    mean = 0.5 * force
    mean_clipped = min(max(mean, lo + abs(half_diff)), hi - abs(half_diff))
    saturated = mean_clipped != mean or half_diff != wanted
    return mean_clipped - half_diff, mean_clipped + half_diff, saturated


@njit(cache=True)
def command(pilot, memory, course: float, speed: float, psi: float,
            nu: tuple[float, float, float], dt: float) -> tuple[float, float]:
    """Thrusts (T_port, T_stbd) in N for one vessel to hold ``course`` (rad, world) at ``speed``
    (m/s), from heading ``psi`` and body velocity ``nu`` = (u, v, r) over ground, ``dt``
    seconds until the next call. ``memory`` (2,): the speed integrator (N) and the crab-angle
    estimate (rad), updated in place."""
    u, v, r = nu
    integral, crab = memory[0], memory[1]
    alpha = min(dt / pilot.crab_filter_time, 1.0)
    if math.hypot(u, v) > pilot.crab_min_speed:
        crab = crab + alpha * (math.atan2(v, u) - crab)
    crab_used = min(max(crab, -pilot.max_crab), pilot.max_crab)
    heading_error = wrap_angle(course - crab_used - psi)

    w, zeta = pilot.bandwidth, pilot.damping_ratio
    rate_ref = w / (2.0 * zeta) * heading_error
    rate_ref = min(max(rate_ref, -pilot.max_yaw_rate), pilot.max_yaw_rate)
    yaw_damping = pilot.d_r + pilot.q_r_turn * abs(rate_ref)
    moment = pilot.m33 * 2.0 * zeta * w * (rate_ref - r) + yaw_damping * rate_ref

    speed_ref = speed * max(math.cos(heading_error), 0.0)
    speed_error = speed_ref - u
    drag = pilot.d_u * speed_ref + pilot.q_u * speed_ref * speed_ref
    force = drag + pilot.m11 / pilot.speed_time_constant * speed_error + integral
    t_port, t_stbd, saturated = allocate(pilot, force, moment)
    if not saturated:
        gain = pilot.m11 / (pilot.speed_time_constant * pilot.integral_time)
        integral = integral + gain * speed_error * dt
    memory[0], memory[1] = integral, crab
    return t_port, t_stbd


class Autopilot:
    """Stateful course + speed controller of one vessel; call `command` every control step.

    The scenes run the same `command` kernel inside their compiled step, one per vessel.
    """

    def __init__(self, params: VesselParams, gains: AutopilotGains | None = None) -> None:
        self.params = params
        self.gains = gains or AutopilotGains()
        self._pilot = pilot_record(params, self.gains)
        self.memory = np.zeros(2)
        """The speed integrator (N) and the crab-angle estimate (rad)."""

    @property
    def max_yaw_rate(self) -> float:
        """Yaw-rate limit of the heading loop (rad/s)."""
        return float(self._pilot[0]["max_yaw_rate"])

    def reset(self) -> None:
        """Forget the speed integrator and the crab-angle estimate."""
        self.memory[:] = 0.0

    def command(self, course: float, speed: float, psi: float,
                body_velocity: tuple[float, float, float], dt: float) -> tuple[float, float]:
        """Thrust commands (T_port, T_stbd) in N for a course (rad, world) and speed (m/s).

        ``psi`` is the present heading (rad), ``body_velocity`` (u, v, r) over ground, ``dt``
        the time until the next call (s).
        """
        u, v, r = body_velocity
        return command(self._pilot[0], self.memory, float(course), float(speed), float(psi),
                       (float(u), float(v), float(r)), float(dt))
