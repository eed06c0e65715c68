"""Coupling the 3-DOF hydrodynamics to MuJoCo, one physics substep at a time.

MuJoCo integrates the rigid body (mass, CG offset and yaw inertia of the compiled MJCF), the
thrusters' lag (actuator activations with ``filterexact`` dynamics, holding the propeller speed
or the thrust, `usv_mujoco.vessel.thrusters`) and contacts. Before every ``mj_step``,
`substep_force` gives the generalized force to write into ``qfrc_applied``: the force that makes
MuJoCo's semi-implicit Euler update land exactly on the body velocity of one
`hydrodynamics.midpoint_step` (added mass, Coriolis and Munk terms, damping, cross-flow drag,
current), driven by the thrusters' midpoint thrust. The actuators themselves apply no force
(gain 0): the thrust law k n|n| is not a MuJoCo gain. Contact impulses come on top.

The coupling keeps the body velocity of the previous substep in MuJoCo's ``userdata`` (so it is
part of MjData: copied with it, zeroed by ``mj_resetData``, and started anew by
`set_planar_state`); the step's midpoint estimate is extrapolated from it.

MuJoCo's update is qvel' = qvel + dt M_q^-1 (qfrc_applied - qfrc_bias + contact), so the force
is M_q (qvel' - qvel) / dt + qfrc_bias, with the joint-space inertia and bias of the planar
rigid body whose CG sits x_g forward of the joints' origin (checked against MuJoCo's own
``qM`` and ``qfrc_bias`` in the tests):

    M_q = [[m, 0, -m x_g sin psi], [0, m, m x_g cos psi], [., ., I_z]],
    qfrc_bias = (-m x_g r^2 cos psi, -m x_g r^2 sin psi, 0).

Why not put M_A into MuJoCo's mass matrix: the matrix of a slide-slide-hinge body is stored
pruned (no x-y entry for a rotated, anisotropic added-mass block) and joint armature cannot make
surge and sway differ. Why not a force from the continuous equations: an explicit first-order
update of the velocity-dependent Coriolis terms lets undamped energy drift by percent over tens
of seconds; the midpoint update conserves it exactly.

Where a vessel's numbers sit in MjData is its `SLOT` record; the kernels (numba) loop over the
slots of a model holding one vessel or many, and `step_vessels` calls MuJoCo's C ``mj_step``
itself (`usv_mujoco.vessel.native`), so a run of substeps makes no Python call.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit, types
from numba.extending import overload

from usv_mujoco.vessel.hydrodynamics import HydroCoefficients, midpoint_step
from usv_mujoco.vessel.model import HISTORY_SIZE, VesselIndices
from usv_mujoco.vessel.native import address, announce_compilation, mj_step
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.thrusters import (
    ThrusterLaw,
    ThrusterStates,
    half_decay,
    midpoint_forces,
    state_command,
    thrust,
)
from usv_mujoco.vessel.weather import Weather, WeatherArrays, weather_loads

SLOT = np.dtype([("qpos", "i8", 3), ("dof", "i8", 3), ("actuator", "i8", 2),
                 ("history", "i8")])
"""Where one vessel's numbers sit in MjData: qpos and dof addresses of (x, y, yaw), actuator ids
of (port, starboard), and the first of its `HISTORY_SIZE` userdata entries."""

BAD_STATE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                      mujoco.mjtWarning.mjWARN_BADQACC)
"""MuJoCo's warnings for a state it had to reset (NaN, inf or huge values): the one table of
an unstable simulation's signs, read by `simulate` and by every batch's stepping."""
BAD_STATE_CODES = np.array([int(w) for w in BAD_STATE_WARNINGS])
"""`BAD_STATE_WARNINGS` as indices into MjData's warnings, for the kernels."""


@njit(cache=True)
def to_body(c: float, s: float, xd: float, yd: float) -> tuple[float, float]:
    """A world-frame velocity (xd, yd) in the body frame of heading psi (c, s = cos, sin psi):
    (u, v) = R(psi)^T (xd, yd)."""
    return c * xd + s * yd, c * yd - s * xd


class Forcing(NamedTuple):
    """What the hydrodynamic forcing of a model's vessels reads (the kernels' argument)."""

    hulls: np.ndarray
    """The vessel's `HULL` record as a (1,) array (`HydroCoefficients.record`: arrays are
    cheaper to hand to compiled code than records)."""
    thrusters: np.ndarray
    """Its (1,) `THRUSTERS` record (`ThrusterLaw.record`)."""
    dt: float
    """The physics timestep (s)."""
    slots: np.ndarray
    """Each vessel's `SLOT` (E,)."""
    currents: np.ndarray
    """Each vessel's world-frame current (east, north) in m/s (E, 2)."""
    weather: Weather
    """The wind and the sea over each vessel, and its clock."""


class DataArrays(NamedTuple):
    """The MjData arrays the forcing reads and writes."""

    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    ctrl: np.ndarray
    qfrc_applied: np.ndarray
    userdata: np.ndarray
    warnings: np.ndarray
    """MuJoCo's warning counts (``data.warning.number``)."""

    @classmethod
    def of(cls, data: mujoco.MjData) -> DataArrays:
        """The arrays of ``data`` (views: writes land in it)."""
        return cls(data.qpos, data.qvel, data.act, data.ctrl, data.qfrc_applied, data.userdata,
                   data.warning.number)


class JointState(NamedTuple):
    """A vessel's pose and joint velocities at the start of a substep."""

    x: float
    """East position of the body origin (m)."""
    y: float
    """North position (m)."""
    psi: float
    """Heading (rad)."""
    xd: float
    """World-frame x velocity of the body origin (m/s)."""
    yd: float
    """World-frame y velocity (m/s)."""
    r: float
    """Yaw rate (rad/s)."""


class Surroundings(NamedTuple):
    """The water and the air around one vessel for one substep."""

    current: tuple[float, float]
    """The world-frame current (east, north), m/s."""
    weather: Weather | None
    """The wind and the sea over the model's vessels; None where neither blows: `apply_forces`
    hands calm water None, so that its compiled step takes no reference to the weather's six
    arrays, which numba counts with atomic operations (60 of the 146 counted per environment
    step before, `benchmarks/refcounts.py`)."""
    vessel: int
    """Which of them this one is."""


class CouplingHistory(NamedTuple):
    """What the coupling kept of the previous substep (a vessel's `HISTORY_SIZE` userdata)."""

    valid: float
    """1 if the previous substep led here, 0 right after the state was set."""
    u: float
    """Its surge velocity (m/s)."""
    v: float
    """Its sway velocity (m/s)."""
    r: float
    """Its yaw rate (rad/s)."""


@njit(cache=True, inline="always")
def substep_force(hull, thrusters, dt: float, decay: float, joints: JointState,
                  thruster_states: ThrusterStates, history: CouplingHistory,
                  surroundings: Surroundings):
    """Generalized force (x N, y N, yaw N m) for the next ``mj_step`` of ``dt`` seconds, and the
    body velocity (u, v, r) now, which is the next substep's history.

    ``decay``: the thrusters' `half_decay` over ``dt``; ``surroundings``: the current (east,
    north) in m/s, and the weather whose wind and waves over this vessel add their loads at
    the midpoint (when it blows at all; else nothing is added, so a calm run is the same bits
    as one without weather). The midpoint velocity is extrapolated from the previous
    substep's, nu* = nu + (nu - nu_before) / 2 (second order, free); right after the state
    was set it is nu itself. Inlined into `apply_forces`: called apart, every vessel's call
    counts references to the arrays it is handed.
    """
    psi, xd, yd, r = joints.psi, joints.xd, joints.yd, joints.r
    c, s = math.cos(psi), math.sin(psi)
    u, v = to_body(c, s, xd, yd)
    half = 0.5 * history.valid
    u_mid = u + half * (u - history.u)
    v_mid = v + half * (v - history.v)
    r_mid = r + half * (r - history.r)
    surge, moment = midpoint_forces(thrusters, thruster_states, decay)
    tau = (surge, 0.0, moment)
    current = surroundings.current
    tau = _with_weather(surroundings, dt, joints, (u_mid, v_mid, r_mid), tau)
    u1, v1, r1 = midpoint_step(hull, (u, v, r), psi, tau, current, dt, (u_mid, v_mid, r_mid))
    # The joint velocities after the step, and M_q (qvel' - qvel) / dt + qfrc_bias.
    psi1 = psi + dt * r1
    c1, s1 = math.cos(psi1), math.sin(psi1)
    dxd = c1 * u1 - s1 * v1 - xd
    dyd = s1 * u1 + c1 * v1 - yd
    dr = r1 - r
    m, mx_g = hull.m, hull.m * hull.x_g
    force_x = (m * dxd - mx_g * s * dr) / dt - mx_g * r * r * c
    force_y = (m * dyd + mx_g * c * dr) / dt - mx_g * r * r * s
    moment_z = (mx_g * (c * dyd - s * dxd) + hull.I_z * dr) / dt
    return force_x, force_y, moment_z, u, v, r


def _with_weather(surroundings: Surroundings, dt: float, joints: JointState, nu_mid, tau):
    """``tau`` plus the wind and wave loads at the substep's midpoint: the pose moved on by
    half a step at the midpoint velocity, the current in the body frame there; ``tau`` itself
    where ``surroundings.weather`` is None or does not blow (nothing added, not even 0). For
    compiled code, which chooses by the weather's type (None: no code at all)."""
    raise TypeError("_with_weather is called from compiled code only")


def _calm(surroundings, dt, joints, nu_mid, tau):
    return tau


def _weathered(surroundings, dt, joints, nu_mid, tau):
    if not surroundings.weather.blowing:
        return tau
    u_mid, v_mid, r_mid = nu_mid
    psi = joints.psi + 0.5 * dt * r_mid
    c, s = math.cos(psi), math.sin(psi)
    x = joints.x + 0.5 * dt * (c * u_mid - s * v_mid)
    y = joints.y + 0.5 * dt * (s * u_mid + c * v_mid)
    u_c, v_c = to_body(c, s, surroundings.current[0], surroundings.current[1])
    fx, fy, fn = weather_loads(surroundings.weather, surroundings.vessel, dt, (x, y), (c, s),
                               nu_mid, (u_c, v_c))
    return tau[0] + fx, tau[1] + fy, tau[2] + fn


@overload(_with_weather, inline="always")
def _with_weather_by_type(surroundings, dt, joints, nu_mid, tau):
    return _calm if isinstance(surroundings[1], types.NoneType) else _weathered


@njit(cache=True)
def apply_forces(forcing, data, active) -> int:
    """Write each ``active`` vessel's hydrodynamic force for the next ``mj_step`` into
    ``qfrc_applied`` and its velocity now into its history (``forcing``: a `Forcing`,
    ``data``: `DataArrays`) and advance its weather clock; the others get no force and keep
    their history and clock. Returns the first vessel whose force is not finite (its state blew
    up), or -1."""
    hull, thrusters = forcing.hulls[0], forcing.thrusters[0]
    dt, slots = forcing.dt, forcing.slots
    qpos, qvel, act, ctrl = data.qpos, data.qvel, data.act, data.ctrl
    qfrc, userdata = data.qfrc_applied, data.userdata
    decay = half_decay(thrusters.time_constant, dt)
    weather = forcing.weather
    blown = -1
    for i in range(len(slots)):
        slot = slots[i]
        if not active[i]:
            for k in range(3):
                qfrc[slot.dof[k]] = 0.0
            continue
        h = slot.history
        joints = JointState(qpos[slot.qpos[0]], qpos[slot.qpos[1]], qpos[slot.qpos[2]],
                            qvel[slot.dof[0]], qvel[slot.dof[1]], qvel[slot.dof[2]])
        states = ThrusterStates(act[slot.actuator[0]], act[slot.actuator[1]],
                                ctrl[slot.actuator[0]], ctrl[slot.actuator[1]])
        history = CouplingHistory(userdata[h], userdata[h + 1], userdata[h + 2], userdata[h + 3])
        current = (forcing.currents[i, 0], forcing.currents[i, 1])
        if weather.blowing:
            fx, fy, fr, u, v, r = substep_force(hull, thrusters, dt, decay, joints, states,
                                                history, Surroundings(current, weather, i))
        else:
            fx, fy, fr, u, v, r = substep_force(hull, thrusters, dt, decay, joints, states,
                                                history, Surroundings(current, None, i))
        weather.steps[i] += 1
        qfrc[slot.dof[0]], qfrc[slot.dof[1]], qfrc[slot.dof[2]] = fx, fy, fr
        userdata[h], userdata[h + 1], userdata[h + 2], userdata[h + 3] = 1.0, u, v, r
        if blown < 0 and not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fr)):
            blown = i
    return blown


@njit(cache=True)
def bad_state_count(warnings, bad) -> int:
    """How often MuJoCo has reset a bad state so far (``warnings``: MjData's warning counts)."""
    total = 0
    for w in bad:
        total += warnings[w]
    return total


@njit(cache=True)
def step_vessels(model_address: int, data_address: int, forcing, data, bad,
                 nstep: int) -> bool:
    """``nstep`` MuJoCo steps with hydrodynamic forcing of every vessel at each (``forcing``: a
    `Forcing`, ``data``: `DataArrays`, ``bad``: `BAD_STATE_CODES`); False if MuJoCo had to reset
    a bad state (the run stops there)."""
    active = np.ones(len(forcing.slots), dtype=np.bool_)
    before = bad_state_count(data.warnings, bad)
    for _ in range(nstep):
        apply_forces(forcing, data, active)
        mj_step(model_address, data_address)
        if bad_state_count(data.warnings, bad) != before:
            return False
    return True


class VesselKernel(NamedTuple):
    """What the compiled kernels take of one vessel's `VesselDynamics`."""

    model_address: int
    data_address: int
    forcing: Forcing
    data: DataArrays
    slots: np.ndarray
    """The vessel's `SLOT` as a (1,) array."""


def vessel_slots(index: VesselIndices) -> np.ndarray:
    """The `SLOT` (shape (1,)) of the vessel at ``index``."""
    slots = np.zeros(1, SLOT)
    slots[0] = (index.qpos, index.dof, index.actuators, index.history.start)
    return slots


class VesselDynamics:
    """Hydrodynamic forcing of the vessel in one (model, data) pair; `step` replaces mj_step.

    The physics timestep is read once, at construction: build a new instance after changing
    ``model.opt.timestep``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        params: VesselParams,
        current: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        check_model(model)
        self.model = model
        self.data = data
        self.index = VesselIndices.of(model)
        dof = self.index.dof
        if np.any(model.dof_damping[dof] != 0) or np.any(model.dof_armature[dof] != 0):
            raise ValueError("the vessel's joints must have no damping or armature: "
                             "VesselParams holds all damping and added mass")
        self.coefficients = rigid_body_coefficients(model, params, self.index.body)
        self.thrusters = ThrusterLaw.of(params)
        """The thrusters' command, lag and thrust law."""
        self._thrusters = self.thrusters.record
        self._slots = vessel_slots(self.index)
        self._currents = np.zeros((1, 2))
        self.current = current
        self.weather = WeatherArrays(params, 1)
        """The wind and the sea over the vessel (`WeatherArrays.set` its vessel 0)."""
        self._dt = float(model.opt.timestep)
        self._addresses = address(model), address(data)
        announce_compilation(step_vessels)

    @property
    def current(self) -> tuple[float, float]:
        """Uniform ocean current over ground, world frame (east, north) in m/s."""
        return tuple(self._currents[0].tolist())

    @current.setter
    def current(self, value: tuple[float, float]) -> None:
        self._currents[0] = as_current(value)

    def pose(self) -> tuple[float, float, float]:
        """Position of the body origin (x m, y m) and heading psi (rad)."""
        q = self.data.qpos[self.index.qpos].tolist()
        return q[0], q[1], q[2]

    def body_velocity(self) -> tuple[float, float, float]:
        """Body-frame velocity over ground of the body origin (u m/s, v m/s, r rad/s)."""
        psi = float(self.data.qpos[self.index.qpos[2]])
        xd, yd, r = self.data.qvel[self.index.dof].tolist()
        return (*to_body(math.cos(psi), math.sin(psi), xd, yd), r)

    def state(self) -> tuple[float, ...]:
        """(x, y, psi, u, v, r, T_port, T_stbd): `pose`, `body_velocity` and `thrust` at once."""
        return (*self.pose(), *self.body_velocity(), *self.thrust())

    def thrust(self) -> tuple[float, float]:
        """Present (lagged) thrust of the port and starboard thrusters (N)."""
        port, stbd = self.data.act[self.index.actuators].tolist()
        return thrust(self._thrusters[0], port), thrust(self._thrusters[0], stbd)

    def command_thrust(self, port: float, starboard: float) -> None:
        """Command the thrusts (N) the thrusters lag towards (saturated to their limits)."""
        law = self._thrusters[0]
        self.data.ctrl[self.index.actuators] = (state_command(law, float(port)),
                                                state_command(law, float(starboard)))

    def set_thrust_state(self, port: float, starboard: float) -> None:
        """Set the thrusters' lagged states to the steady states of these thrusts (N)."""
        law = self._thrusters[0]
        self.data.act[self.index.actuators] = (state_command(law, float(port)),
                                               state_command(law, float(starboard)))

    def kernel_arguments(self) -> VesselKernel:
        """What the compiled kernels take: views of MjData and of the forcing's arrays."""
        forcing = Forcing(self.coefficients.record, self._thrusters, self._dt, self._slots,
                          self._currents, self.weather.record())
        return VesselKernel(*self._addresses, forcing, DataArrays.of(self.data), self._slots)

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics substeps with hydrodynamic forcing at every one (a state
        MuJoCo has to reset stops the run; `warning_counts` tells)."""
        vessel = self.kernel_arguments()
        step_vessels(vessel.model_address, vessel.data_address, vessel.forcing, vessel.data,
                     BAD_STATE_CODES, int(nstep))


def check_model(model: mujoco.MjModel) -> None:
    """ValueError unless ``model`` integrates with MuJoCo's Euler integrator, the update the
    coupling's force is exact for."""
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        raise ValueError(f"the vessel coupling needs MuJoCo's Euler integrator (the force it "
                         f"writes is exact for that update), got integrator "
                         f"{model.opt.integrator}")


def rigid_body_coefficients(model: mujoco.MjModel, params: VesselParams,
                            body: int) -> HydroCoefficients:
    """The hull coefficients of ``params`` with the rigid-body terms of the compiled ``body``."""
    return HydroCoefficients.from_params(
        params, mass=float(model.body_mass[body]),
        yaw_inertia=float(model.body_inertia[body][2]), cg_x=float(model.body_ipos[body][0]))


def warning_counts(data: mujoco.MjData) -> dict[str, int]:
    """MuJoCo warnings raised so far, by name (empty when none)."""
    return {
        mujoco.mjtWarning(i).name: int(w.number)
        for i, w in enumerate(data.warning)
        if w.number > 0
    }


def set_planar_state(
    data: mujoco.MjData,
    index: VesselIndices,
    pose: tuple[float, float, float],
    body_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> None:
    """Place the body origin at (x m, y m, psi rad) moving at body velocity (u, v, r); the
    coupling's history starts anew."""
    x, y, psi = pose
    u, v, r = body_velocity
    c, s = math.cos(psi), math.sin(psi)
    data.qpos[index.qpos] = (x, y, psi)
    data.qvel[index.dof] = (c * u - s * v, s * u + c * v, r)
    data.userdata[index.history] = 0.0


def as_current(value: object) -> tuple[float, float]:
    """Validate a current given as two numbers (east, north) in m/s."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"current must be two finite numbers (east, north) in m/s, got {value!r}")
    return float(arr[0]), float(arr[1])


__all__ = ["BAD_STATE_CODES", "HISTORY_SIZE", "SLOT", "CouplingHistory", "DataArrays", "Forcing",
           "JointState", "Surroundings", "VesselDynamics", "VesselKernel", "apply_forces",
           "as_current", "set_planar_state", "step_vessels", "substep_force", "warning_counts"]
