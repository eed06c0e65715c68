"""`simulate`: open-loop thrust runs of one vessel on open water, the public physics entry point.

Used by tests, sensitivity studies and anyone checking the model from outside: it builds the
vessel scene for the given parameters, holds (or follows) thrust commands per control step and
returns the sampled trajectory. A run longer than `MAX_STEPS` control steps is refused before
anything is built, and a run whose dynamics blow up (MuJoCo finds a non-finite or huge
position, velocity or acceleration and resets the state) raises `PhysicsError`, as the suite's
environments do, instead of returning a trajectory of the reset state.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
from dm_control.rl.control import PhysicsError
from numba import njit

from usv_mujoco.vessel.coupling import (
    BAD_STATE_CODES,
    BAD_STATE_WARNINGS,
    VesselDynamics,
    as_current,
    bad_state_count,
    set_planar_state,
    step_vessels,
    to_body,
    warning_counts,
)
from usv_mujoco.vessel.model import build_model
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.thrusters import state_command, thrust
from usv_mujoco.vessel.waves import SeaState, WaveField
from usv_mujoco.vessel.wind import WindField, WindRealization

CONDITIONS = {"initial_thrust": (0.0, 0.0), "wind": None, "waves": None, "seed": 0}
"""`simulate`'s keyword-only conditions and their defaults."""
MAX_STEPS = 10_000_000
"""The most control steps one run samples: 72 bytes each (the state and time), 0.7 GB in all;
at the default 0.1 s step, 11.6 days of simulated time."""


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Vessel state sampled at every control step, t = 0 included (SI units, world frame).

    Positions and velocities are those of the body origin (the hull's midship point, where the
    joints, thrusters and cross-flow strips are measured); the ``*_cg`` properties give the
    centre of gravity's, which lies `cg_x` forward of it.
    """

    t: np.ndarray
    """Time (s)."""
    x: np.ndarray
    """East position of the body origin (m)."""
    y: np.ndarray
    """North position of the body origin (m)."""
    psi: np.ndarray
    """Heading (rad, counter-clockwise from east, unwrapped)."""
    u: np.ndarray
    """Surge velocity over ground (m/s)."""
    v: np.ndarray
    """Sway velocity over ground, positive to port (m/s)."""
    r: np.ndarray
    """Yaw rate (rad/s)."""
    thrust: np.ndarray
    """Lagged thrust of (port, starboard) thrusters, shape (n, 2) (N)."""
    warnings: dict[str, int]
    """MuJoCo warnings raised during the run (empty when none)."""
    cg_x: float = 0.0
    """Distance of the centre of gravity forward of the body origin (m)."""

    @property
    def x_cg(self) -> np.ndarray:
        """East position of the centre of gravity (m)."""
        return self.x + self.cg_x * np.cos(self.psi)

    @property
    def y_cg(self) -> np.ndarray:
        """North position of the centre of gravity (m)."""
        return self.y + self.cg_x * np.sin(self.psi)

    @property
    def v_cg(self) -> np.ndarray:
        """Sway velocity over ground of the centre of gravity, v + x_g r (m/s)."""
        return self.v + self.cg_x * self.r

    @property
    def speed_cg(self) -> np.ndarray:
        """Speed over ground of the centre of gravity (m/s)."""
        return np.hypot(self.u, self.v_cg)

    @property
    def path_length(self) -> float:
        """Distance travelled over ground (m)."""
        return float(np.sum(np.hypot(np.diff(self.x), np.diff(self.y))))

    @property
    def speed(self) -> np.ndarray:
        """Speed over ground (m/s)."""
        return np.hypot(self.u, self.v)


def simulate(
    params: VesselParams,
    thrust: tuple[float, float] | np.ndarray,
    duration: float,
    control_timestep: float = 0.1,
    initial_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
    current: tuple[float, float] = (0.0, 0.0),
    physics_timestep: float | None = None,
    **conditions,
) -> Trajectory:
    """Simulate ``duration`` seconds with the body origin starting at the origin, heading east.

    ``thrust`` is a constant (T_port, T_stbd) command in N or an array of shape (n_steps, 2)
    with one command per control step; commands are saturated and lagged by the thrusters.
    ``initial_velocity`` is the body velocity (u m/s, v m/s, r rad/s) at t = 0; ``current``
    the uniform world-frame current (m/s). ``physics_timestep`` defaults to the MJCF's
    (0.01 s) and must divide the control timestep. ``conditions``, keyword only (`CONDITIONS`):
    ``initial_thrust`` the thrusters' steady thrust (N) at t = 0 (default (0, 0): at rest);
    ``wind`` a `WindField` (its gusts drawn from ``seed``) or one realization of it;
    ``waves`` a `SeaState` (its components drawn from ``seed``, after the wind's) or a
    `WaveField`; both start at t = 0 (default None: none); ``seed`` (default 0). Raises
    ValueError for bad arguments or more than `MAX_STEPS` control steps, and `PhysicsError`
    if the dynamics blow up.
    """
    unknown = sorted(set(conditions) - set(CONDITIONS))
    if unknown:
        raise ValueError(f"simulate got unknown keyword arguments {unknown}; valid: "
                         f"{list(CONDITIONS)} besides the named parameters")
    conditions = {**CONDITIONS, **conditions}
    if not isinstance(params, VesselParams):
        raise ValueError(f"params must be a VesselParams, got {type(params).__name__}")
    n_steps, control_timestep = _control_steps(duration, control_timestep)
    model = build_model(params, physics_timestep=_optional_timestep(physics_timestep))
    n_sub = _whole_ratio("control_timestep", control_timestep, "physics_timestep",
                         float(model.opt.timestep))
    commands = _thrust_commands(thrust, n_steps)
    nu0 = _finite_vector("initial_velocity", initial_velocity, 3, "(u, v, r)")
    thrust0 = _finite_vector("initial_thrust", conditions["initial_thrust"], 2,
                             "(T_port, T_stbd) in N")
    data = mujoco.MjData(model)
    dynamics = VesselDynamics(model, data, params, as_current(current))
    _set_weather(dynamics, params, conditions["wind"], conditions["waves"], conditions["seed"])
    set_planar_state(data, dynamics.index, (0.0, 0.0, 0.0), tuple(nu0))
    dynamics.set_thrust_state(*thrust0)
    mujoco.mj_forward(model, data)

    samples = _run(dynamics, data, commands, n_sub, control_timestep)
    return Trajectory(
        t=np.arange(n_steps + 1) * control_timestep,
        x=samples[:, 0],
        y=samples[:, 1],
        psi=samples[:, 2],
        u=samples[:, 3],
        v=samples[:, 4],
        r=samples[:, 5],
        thrust=samples[:, 6:8],
        warnings=warning_counts(data),
        cg_x=dynamics.coefficients.cg_x,
    )


def _set_weather(dynamics: VesselDynamics, params: VesselParams, wind, waves, seed) -> None:
    """Put ``wind`` and ``waves`` (realized from ``seed`` where they are fields) over the
    vessel of ``dynamics``."""
    if wind is None and waves is None:
        return
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    rng = np.random.default_rng(seed)
    mean, gusts = (0.0, 0.0), None
    if isinstance(wind, WindField):
        wind = wind.realize(rng)
    if isinstance(wind, WindRealization):
        mean, gusts = wind.mean_velocity, wind.gust_rows()
    elif wind is not None:
        raise ValueError(f"wind must be None, a WindField or a WindRealization, got {wind!r}")
    if isinstance(waves, SeaState):
        waves = waves.realize(rng)
    if isinstance(waves, WaveField):
        waves = waves.rows(params.draft)
    elif waves is not None:
        raise ValueError(f"waves must be None, a SeaState or a WaveField, got {waves!r}")
    dynamics.weather.set(0, mean, gusts, waves)


def _control_steps(duration: float, control_timestep: float) -> tuple[int, float]:
    """The control steps in ``duration`` s (checked: whole, at most `MAX_STEPS`), and the
    checked control timestep (s)."""
    duration = _positive_finite("duration", duration, allow_zero=True)
    control_timestep = _positive_finite("control_timestep", control_timestep)
    n_steps = _whole_ratio("duration", duration, "control_timestep", control_timestep)
    if n_steps > MAX_STEPS:
        raise ValueError(f"duration / control_timestep = {duration:g} s / {control_timestep:g} s "
                         f"is {n_steps} control steps; simulate samples at most MAX_STEPS = "
                         f"{MAX_STEPS} (about {72 * MAX_STEPS / 1e9:.1f} GB): shorten the run or "
                         f"lengthen the step")
    return n_steps, control_timestep


def _run(dynamics: VesselDynamics, data: mujoco.MjData, commands: np.ndarray, n_sub: int,
         control_timestep: float) -> np.ndarray:
    """The state rows (n_steps + 1, 8) of `VesselDynamics.state` under one thrust command per
    control step of ``n_sub`` substeps; `PhysicsError` at the first blow-up."""
    samples = np.empty((len(commands) + 1, 8))
    blown = _run_commands(dynamics.kernel_arguments(), BAD_STATE_CODES,
                          np.ascontiguousarray(commands, dtype=float), int(n_sub), samples)
    if blown >= 0:
        raise PhysicsError(_blow_up(data, (blown + 1) * control_timestep))
    return samples


@njit(cache=True)
def _state_row(vessel, row) -> None:
    """`VesselDynamics.state` of ``vessel`` (a `VesselKernel`) into ``row`` (8,)."""
    slot, data = vessel.slots[0], vessel.data
    thrusters = vessel.forcing.thrusters[0]
    psi = data.qpos[slot.qpos[2]]
    u, v = to_body(math.cos(psi), math.sin(psi), data.qvel[slot.dof[0]], data.qvel[slot.dof[1]])
    row[0], row[1], row[2] = data.qpos[slot.qpos[0]], data.qpos[slot.qpos[1]], psi
    row[3], row[4], row[5] = u, v, data.qvel[slot.dof[2]]
    row[6] = thrust(thrusters, data.act[slot.actuator[0]])
    row[7] = thrust(thrusters, data.act[slot.actuator[1]])


@njit(cache=True, nogil=True)
def _run_commands(vessel, bad, commands, n_sub: int, samples) -> int:
    """The whole run in compiled code: ``samples`` (n_steps + 1, 8) of the state after each
    control step of ``n_sub`` substeps under ``commands`` (n_steps, 2) (``vessel``: a
    `VesselKernel`, ``bad``: `BAD_STATE_CODES`). Returns the control step after which the
    dynamics had blown up (MuJoCo reset a bad state, or a non-finite state), or -1."""
    slot, data = vessel.slots[0], vessel.data
    thrusters = vessel.forcing.thrusters[0]
    _state_row(vessel, samples[0])
    for k in range(len(commands)):
        for side in range(2):
            data.ctrl[slot.actuator[side]] = state_command(thrusters, commands[k, side])
        step_vessels(vessel.model_address, vessel.data_address, vessel.forcing, data, bad,
                     n_sub)
        row = samples[k + 1]
        _state_row(vessel, row)
        total = 0.0  # not finite: a non-finite value, or one near the largest float
        for value in row:
            total += value
        if bad_state_count(data.warnings, bad) > 0 or not math.isfinite(total):
            return k
    return -1


def _blow_up(data: mujoco.MjData, t: float) -> str:
    """Why the simulation stopped at time ``t``, in one line."""
    found = [w.name for w in BAD_STATE_WARNINGS
             if data.warning[w].number] or ["non-finite state"]
    return (f"the dynamics blew up by t = {t:g} s ({', '.join(found)}: a non-finite or huge "
            f"position, velocity or acceleration, and MuJoCo reset the state); the vessel "
            f"parameters, current or thrust make the simulation unstable")


def _finite_vector(name: str, value: object, size: int, meaning: str) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {size} finite numbers {meaning}, got {value!r}")
    return tuple(arr.tolist())


def _positive_finite(name: str, value: float, allow_zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number of seconds, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound} (s), got {value!r}")
    return x


def _optional_timestep(value: float | None) -> float | None:
    return None if value is None else _positive_finite("physics_timestep", value)


def _whole_ratio(num_name: str, num: float, den_name: str, den: float) -> int:
    n = round(num / den)
    if (num > 0 and n < 1) or abs(n * den - num) > 1e-9 * max(1.0, num):
        raise ValueError(f"{num_name} ({num} s) must be a whole multiple of {den_name} ({den} s)")
    return int(n)


def _thrust_commands(thrust: object, n_steps: int) -> np.ndarray:
    arr = np.asarray(thrust, dtype=float)
    if arr.shape == (2,):
        arr = np.broadcast_to(arr, (n_steps, 2))
    elif arr.shape != (n_steps, 2):
        raise ValueError(
            f"thrust must be a pair (T_port, T_stbd) in N or an array of shape ({n_steps}, 2) "
            f"(one command per control step), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("thrust commands must be finite numbers (N)")
    return arr
