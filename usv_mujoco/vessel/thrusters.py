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
q(dt/2) = q_c + (q - q_c) e^(-dt / 2T), which keeps the whole update second order. The kernels
(numba) take a `THRUSTERS` record and work on one vessel.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from usv_mujoco.vessel.params import VesselParams

THRUSTERS = np.dtype([
    ("propeller", "b1"), ("k_forward", "f8"), ("k_reverse", "f8"),
    ("state_min", "f8"), ("state_max", "f8"), ("time_constant", "f8"), ("lever_arm", "f8"),
])
"""The thrusters for the kernels: whether the state is a propeller speed, the thrust
coefficients k (N s^2/rad^2), the state's range, the lag T (s) and the lever arm (m)."""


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

    @property
    def record(self) -> np.ndarray:
        """The `THRUSTERS` record (shape (1,)) of this law, for the kernels."""
        record = np.zeros(1, THRUSTERS)
        k_forward, k_reverse = self.coefficients or (0.0, 0.0)
        record[0] = (self.coefficients is not None, k_forward, k_reverse, *self.state_range,
                     self.time_constant_s, self.lever_arm_m)
        record.flags.writeable = False
        return record

    def half_decay(self, dt: float) -> float:
        """`half_decay` of this law's lag over a substep of ``dt`` seconds."""
        return half_decay(self.time_constant_s, dt)


class ThrusterStates(NamedTuple):
    """Both thrusters' lagged states and state commands at the start of a substep."""

    state_port: float
    state_stbd: float
    command_port: float
    command_stbd: float


@njit(cache=True)
def half_decay(time_constant: float, dt: float) -> float:
    """e^(-dt / 2T): how much of a state's distance to its command is left after dt/2 under a
    lag of ``time_constant`` T (s)."""
    return math.exp(-0.5 * dt / time_constant)


@njit(cache=True)
def thrust(thrusters, state: float) -> float:
    """Thrust (N) of one thruster at lagged state ``state``."""
    if not thrusters.propeller:
        return state
    k = thrusters.k_forward if state > 0.0 else thrusters.k_reverse
    return k * state * abs(state)


@njit(cache=True)
def state_command(thrusters, thrust_n: float) -> float:
    """The state command (clipped to the state's range) whose steady thrust is ``thrust_n``."""
    if thrusters.propeller:
        if thrust_n > 0.0:
            command = math.sqrt(thrust_n / thrusters.k_forward)
        else:
            command = -math.sqrt(-thrust_n / thrusters.k_reverse)
    else:
        command = thrust_n
    return min(max(command, thrusters.state_min), thrusters.state_max)


@njit(cache=True)
def midpoint_forces(thrusters, states: ThrusterStates, decay: float) -> tuple[float, float]:
    """Surge force (N) and yaw moment (N m, counter-clockwise) of the thrusters in the middle of
    a substep that starts at their ``states`` under their commands (clipped to the state's range
    first, as MuJoCo does); ``decay`` is the substep's `half_decay`."""
    lo, hi = thrusters.state_min, thrusters.state_max
    port = min(max(states.command_port, lo), hi)
    stbd = min(max(states.command_stbd, lo), hi)
    t_port = thrust(thrusters, port + (states.state_port - port) * decay)
    t_stbd = thrust(thrusters, stbd + (states.state_stbd - stbd) * decay)
    return t_port + t_stbd, thrusters.lever_arm * (t_stbd - t_port)
