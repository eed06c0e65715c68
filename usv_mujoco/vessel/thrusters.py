"""The two stern thrusters: commands, their first-order lag, and the thrust they give.

Each thruster has one lagged state q (MuJoCo's actuator activation): the propeller speed n
(rad/s) when `VesselParams.propeller_coefficients` is set, as in Fossen's Otter, or else the
thrust itself (N). q follows its command q_c as dq/dt = (q_c - q) / T (MuJoCo's ``filterexact``
integrates this exactly over a substep, with q_c clipped to the actuator's ``ctrlrange``), and
the thrust is

    T = k_forward n|n| (n > 0),  k_reverse n|n| (n <= 0)    (propeller speed), or  T = q.

A thrust command T_c becomes the state command whose steady thrust is T_c: q_c = sqrt(T_c /
k_forward) or -sqrt(-T_c / k_reverse), or T_c itself. After a step from rest to full speed the
propeller model's thrust therefore rises as (1 - e^(-t/T))^2, the thrust model's as
(1 - e^(-t/T)).

Over a substep of dt the coupling applies the thrust at the state's midpoint,
q(dt/2) = q_c + (q - q_c) e^(-dt / 2T), which keeps the whole update second order. Like
`usv_mujoco.vessel.hydrodynamics`, the functions take an ``xp`` namespace (`FLOATS` or numpy)
so one implementation serves a single vessel and a batch.
"""

from __future__ import annotations

import dataclasses
import math

from usv_mujoco.vessel.arrays import FLOATS
from usv_mujoco.vessel.params import VesselParams


@dataclasses.dataclass(frozen=True)
class ThrusterLaw:
    """How a thruster's command, lagged state and thrust relate (per thruster, SI units)."""

    time_constant_s: float
    """Lag time constant T (s)."""
    state_range: tuple[float, float]
    """(lowest, highest) lagged state: propeller speeds (rad/s) or thrusts (N)."""
    coefficients: tuple[float, float] | None
    """(k_forward, k_reverse) (N s^2/rad^2), or None when the thrust itself lags."""
    lever_arm_m: float
    """Lateral distance of each thruster from the centre line (m)."""
    _k_mean: float = dataclasses.field(init=False, repr=False, compare=False)
    _k_half: float = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        k_forward, k_reverse = self.coefficients or (0.0, 0.0)
        object.__setattr__(self, "_k_mean", 0.5 * (k_forward + k_reverse))
        object.__setattr__(self, "_k_half", 0.5 * (k_forward - k_reverse))

    @classmethod
    def of(cls, params: VesselParams) -> ThrusterLaw:
        """The thrusters of ``params``."""
        k = params.propeller_coefficients
        if k is None:
            state_range = (-params.max_thrust_reverse, params.max_thrust_forward)
        else:
            state_range = (-math.sqrt(params.max_thrust_reverse / k[1]),
                           math.sqrt(params.max_thrust_forward / k[0]))
        return cls(params.thruster_time_constant, state_range, k, params.thruster_lever_arm)

    def command(self, thrust, xp=FLOATS):
        """The state command (clipped to `state_range`) whose steady thrust is ``thrust`` (N)."""
        lo, hi = self.state_range
        if self.coefficients is None:
            return xp.minimum(xp.maximum(thrust, lo), hi)
        k = self._k_mean + self._k_half * xp.copysign(1.0, thrust)
        speed = xp.copysign((abs(thrust) / k) ** 0.5, thrust)
        return xp.minimum(xp.maximum(speed, lo), hi)

    def thrust(self, state, xp=FLOATS):
        """Thrust (N) of one thruster at lagged state ``state``."""
        if self.coefficients is None:
            return state
        return state * (self._k_mean * abs(state) + self._k_half * state)

    def half_decay(self, dt: float) -> float:
        """e^(-dt / 2T): how much of the state's distance to its command is left after dt/2."""
        return math.exp(-0.5 * dt / self.time_constant_s)

    def forces(self, t_port, t_stbd):
        """Surge force (N) and yaw moment (N m, counter-clockwise) of the two thrusts."""
        return t_port + t_stbd, self.lever_arm_m * (t_stbd - t_port)

    def midpoint_forces(self, state_port, state_stbd, command_port, command_stbd,
                        half_decay: float, xp=FLOATS):
        """Surge force (N) and yaw moment (N m) of the thrusters at the middle of a substep that
        starts at their states under their state commands (clipped to `state_range` first, as
        MuJoCo does); ``half_decay`` is `half_decay` of the substep."""
        lo, hi = self.state_range
        port = xp.minimum(xp.maximum(command_port, lo), hi)
        stbd = xp.minimum(xp.maximum(command_stbd, lo), hi)
        t_port = self.thrust(port + (state_port - port) * half_decay, xp)
        t_stbd = self.thrust(stbd + (state_stbd - stbd) * half_decay, xp)
        return t_port + t_stbd, self.lever_arm_m * (t_stbd - t_port)
