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
from typing import Any

import numpy as np

from usv_mujoco.vessel.arrays import FLOATS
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


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi) (rad)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class Autopilot:
    """Stateful course + speed controller; call `command` every control step.

    ``Autopilot(params)`` steers one vessel in plain floats; ``Autopilot(params, envs=N)``
    steers N vessels at once with numpy arrays of shape (N,), with the same formulas.
    """

    def __init__(self, params: VesselParams, gains: AutopilotGains | None = None,
                 envs: int | None = None) -> None:
        self.params = params
        self.gains = gains or AutopilotGains()
        full_moment = params.thruster_lever_arm * (
            params.max_thrust_forward + params.max_thrust_reverse
        )
        self.max_yaw_rate = self.gains.max_yaw_rate_fraction * params.steady_yaw_rate(full_moment)
        """Yaw-rate limit of the heading loop (rad/s)."""
        self._m11, self._m33 = params.mass_matrix[0][0], params.mass_matrix[2][2]
        self._yaw_quadratic = params.yaw_quadratic_damping
        self._envs = envs
        self._xp = FLOATS if envs is None else np
        self._speed_integral_n: Any = 0.0 if envs is None else np.zeros(envs)
        self._crab_rad: Any = 0.0 if envs is None else np.zeros(envs)

    def reset(self, envs: Any = None) -> None:
        """Forget the speed integrator and the crab-angle estimate (of ``envs``, default all)."""
        if self._envs is None:
            self._speed_integral_n = self._crab_rad = 0.0
        else:
            self._speed_integral_n[slice(None) if envs is None else envs] = 0.0
            self._crab_rad[slice(None) if envs is None else envs] = 0.0

    def command(self, course, speed, psi, body_velocity, dt: float, active=None):
        """Thrust commands (T_port, T_stbd) in N for a course (rad, world) and speed (m/s).

        ``psi`` is the present heading (rad), ``body_velocity`` (u, v, r) over ground, ``dt``
        the time until the next call (s); floats, or arrays of shape (N,). With N vessels,
        ``active`` (N,) marks those that step: the others keep their state and get no thrust.
        """
        if active is not None:
            kept = self._speed_integral_n.copy(), self._crab_rad.copy()
            t_port, t_stbd = self.command(course, speed, psi, body_velocity, dt)
            self._speed_integral_n = np.where(active, self._speed_integral_n, kept[0])
            self._crab_rad = np.where(active, self._crab_rad, kept[1])
            return np.where(active, t_port, 0.0), np.where(active, t_stbd, 0.0)
        p, g, xp = self.params, self.gains, self._xp
        u, v, r = body_velocity
        alpha = min(dt / g.crab_filter_time_s, 1.0)
        crab_now = self._crab_rad + alpha * (xp.arctan2(v, u) - self._crab_rad)
        self._crab_rad = xp.where(xp.hypot(u, v) > g.crab_min_speed_m_s, crab_now,
                                  self._crab_rad)
        crab = xp.minimum(xp.maximum(self._crab_rad, -g.max_crab_rad), g.max_crab_rad)
        heading_error = wrap_angle(course - crab - psi)

        m11, m33 = self._m11, self._m33
        w, zeta = g.heading_bandwidth_rad_s, g.heading_damping_ratio
        rate_ref = w / (2.0 * zeta) * heading_error
        rate_ref = xp.minimum(xp.maximum(rate_ref, -self.max_yaw_rate), self.max_yaw_rate)
        yaw_damping = p.linear_damping[2] + self._yaw_quadratic * abs(rate_ref)
        moment = m33 * 2.0 * zeta * w * (rate_ref - r) + yaw_damping * rate_ref

        speed_ref = speed * xp.maximum(xp.cos(heading_error), 0.0)
        speed_error = speed_ref - u
        drag = p.linear_damping[0] * speed_ref + p.quadratic_damping[0] * speed_ref * speed_ref
        force = drag + m11 / g.speed_time_constant_s * speed_error + self._speed_integral_n
        t_port, t_stbd, saturated = self._allocate(force, moment)
        gain = m11 / (g.speed_time_constant_s * g.speed_integral_time_s)
        self._speed_integral_n = xp.where(
            saturated, self._speed_integral_n, self._speed_integral_n + gain * speed_error * dt)
        return t_port, t_stbd

    def _allocate(self, force, moment):
        """Split surge force and yaw moment over the thrusters, keeping the moment first."""
        p, xp = self.params, self._xp
        hi, lo = p.max_thrust_forward, -p.max_thrust_reverse
        wanted = moment / (2.0 * p.thruster_lever_arm)
        half_diff = xp.minimum(xp.maximum(wanted, 0.5 * (lo - hi)), 0.5 * (hi - lo))
        mean = 0.5 * force
        mean_clipped = xp.minimum(xp.maximum(mean, lo + abs(half_diff)), hi - abs(half_diff))
        saturated = xp.logical_or(mean_clipped != mean, half_diff != wanted)
        return mean_clipped - half_diff, mean_clipped + half_diff, saturated
