"""Coupling the 3-DOF hydrodynamics to MuJoCo, one physics substep at a time.

MuJoCo integrates the rigid body (mass, CG offset and yaw inertia of the compiled MJCF), the
thrusters' lag (actuator activations with ``filterexact`` dynamics, holding the propeller speed
or the thrust, `usv_mujoco.vessel.thrusters`) and contacts. Before every `mujoco.mj_step`,
`substep_force` gives the generalized force to write into ``qfrc_applied``: the force that makes
MuJoCo's semi-implicit Euler update land exactly on the body velocity of one step of
`hydrodynamics.step_body_velocity` (added mass, Coriolis and Munk terms, damping, cross-flow
drag, current), driven by the thrusters' midpoint thrust. The actuators themselves apply no
force (gain 0): the thrust law k n|n| is not a MuJoCo gain. Contact impulses come on top.

The coupling keeps the body velocity of the previous substep in MuJoCo's ``userdata`` (so it is
part of MjData: copied with it, zeroed by ``mj_resetData``, and started anew by
`set_planar_state`); the step's midpoint estimate is extrapolated from it.

MuJoCo's update is qvel' = qvel + dt M_q^-1 (qfrc_applied - qfrc_bias + contact), so the force
is M_q (qvel' - qvel) / dt + qfrc_bias, with the joint-space inertia and bias of the planar
rigid body whose CG sits x_g forward of the joints' origin (checked against MuJoCo's own
``qM`` and ``qfrc_bias`` in the tests):

    M_q = [[m, 0, -m x_g sin psi], [0, m, m x_g cos psi], [., ., I_CO]],
    qfrc_bias = (-m x_g r^2 cos psi, -m x_g r^2 sin psi, 0).

Why not put M_A into MuJoCo's mass matrix: the matrix of a slide-slide-hinge body is stored
pruned (no x-y entry for a rotated, anisotropic added-mass block) and joint armature cannot make
surge and sway differ. Why not a force from the continuous equations: an explicit first-order
update of the velocity-dependent Coriolis terms lets undamped energy drift by percent over tens
of seconds; the midpoint update conserves it exactly.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from usv_mujoco.vessel.arrays import FLOATS
from usv_mujoco.vessel.hydrodynamics import HydroCoefficients, midpoint_step
from usv_mujoco.vessel.model import HISTORY_SIZE, VesselIndices
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.thrusters import ThrusterLaw


def substep_force(coeffs: HydroCoefficients, law: ThrusterLaw, half_decay: float, psi, xd, yd,
                  r, state_port, state_stbd, command_port, command_stbd, current, dt: float,
                  history, xp=FLOATS):
    """Generalized force (x N, y N, yaw N m) for the next ``mj_step`` of ``dt`` seconds, and the
    body velocity (u, v, r) now, which is the next substep's ``history``.

    ``psi``, ``(xd, yd, r)``: heading and joint velocities now; ``state_*``, ``command_*``: the
    thrusters' lagged states and commands; ``current``: world-frame current or None;
    ``history``: (valid, u, v, r) of the previous substep, valid 1 if it led here, else 0.
    Floats, or arrays of shape (N,) with ``xp=numpy``.

    The midpoint velocity is extrapolated from the previous substep's, nu* = nu + (nu -
    nu_previous) / 2 (second order, free); right after the state was set it is nu itself.
    """
    c, s = xp.cos(psi), xp.sin(psi)
    u, v = c * xd + s * yd, c * yd - s * xd
    valid, u0, v0, r0 = history
    half = 0.5 * valid
    midpoint = (u + half * (u - u0), v + half * (v - v0), r + half * (r - r0))
    surge, moment = law.midpoint_forces(state_port, state_stbd, command_port, command_stbd,
                                        half_decay, xp)
    u1, v1, r1 = midpoint_step(coeffs, u, v, r, psi, (surge, 0.0, moment), current, dt,
                               midpoint, xp)
    psi1 = psi + dt * r1
    c1, s1 = xp.cos(psi1), xp.sin(psi1)
    dxd = c1 * u1 - s1 * v1 - xd  # joint velocity changes over the step
    dyd = s1 * u1 + c1 * v1 - yd
    inv_dt = 1.0 / dt
    m_dt, mxg_dt = coeffs.mass * inv_dt, coeffs.mass * coeffs.cg_x * inv_dt
    dr = r1 - r
    turn = mxg_dt * dr  # m x_g r_dot
    centripetal = coeffs.mass * coeffs.cg_x * r * r  # m x_g r^2
    return (m_dt * dxd - s * turn - c * centripetal,
            m_dt * dyd + c * turn - s * centripetal,
            mxg_dt * (c * dyd - s * dxd) + coeffs.yaw_inertia_origin * inv_dt * dr), (u, v, r)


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
        if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
            raise ValueError(
                f"VesselDynamics needs MuJoCo's Euler integrator (the force it writes is "
                f"exact for that update), got integrator {model.opt.integrator}"
            )
        self.model = model
        self.data = data
        self.index = VesselIndices.of(model)
        dof = self.index.dof
        if np.any(model.dof_damping[dof] != 0) or np.any(model.dof_armature[dof] != 0):
            raise ValueError("the vessel's joints must have no damping or armature: "
                             "VesselParams holds all damping and added mass")
        body = self.index.body
        self.coefficients = HydroCoefficients.from_params(
            params,
            mass=float(model.body_mass[body]),
            yaw_inertia=float(model.body_inertia[body][2]),
            cg_x=float(model.body_ipos[body][0]),
        )
        self.thrusters = ThrusterLaw.of(params)
        """The thrusters' command, lag and thrust law."""
        self.current = current
        self._qx, self._qy, self._qpsi = (int(i) for i in self.index.qpos)
        self._vx, self._vy, self._vr = (int(i) for i in self.index.dof)
        self._port, self._stbd = (int(i) for i in self.index.actuators)
        # MjData hands out the same array objects every time: keep them for the hot loop.
        self._qpos, self._qvel, self._act, self._ctrl = data.qpos, data.qvel, data.act, data.ctrl
        self._qfrc = data.qfrc_applied
        self._history = data.userdata[self.index.history]
        self._dt = float(model.opt.timestep)
        self._half_decay = self.thrusters.half_decay(self._dt)

    @property
    def current(self) -> tuple[float, float]:
        """Uniform ocean current over ground, world frame (east, north) in m/s."""
        return self._current

    @current.setter
    def current(self, value: tuple[float, float]) -> None:
        self._current = as_current(value)
        self._still = self._current == (0.0, 0.0)

    def pose(self) -> tuple[float, float, float]:
        """Position of the body origin (x m, y m) and heading psi (rad)."""
        q = self._qpos.tolist()
        return q[self._qx], q[self._qy], q[self._qpsi]

    def body_velocity(self) -> tuple[float, float, float]:
        """Body-frame velocity over ground of the body origin (u m/s, v m/s, r rad/s)."""
        psi = self._qpos.tolist()[self._qpsi]
        c, s = math.cos(psi), math.sin(psi)
        qv = self._qvel.tolist()
        xd, yd = qv[self._vx], qv[self._vy]
        return c * xd + s * yd, -s * xd + c * yd, qv[self._vr]

    def state(self) -> tuple[float, ...]:
        """(x, y, psi, u, v, r, T_port, T_stbd): `pose`, `body_velocity` and `thrust` at once."""
        q, qv, act = self._qpos.tolist(), self._qvel.tolist(), self._act.tolist()
        psi = q[self._qpsi]
        c, s = math.cos(psi), math.sin(psi)
        xd, yd = qv[self._vx], qv[self._vy]
        thrust = self.thrusters.thrust
        return (q[self._qx], q[self._qy], psi, c * xd + s * yd, -s * xd + c * yd, qv[self._vr],
                thrust(act[self._port]), thrust(act[self._stbd]))

    def thrust(self) -> tuple[float, float]:
        """Present (lagged) thrust of the port and starboard thrusters (N)."""
        act = self._act.tolist()
        return self.thrusters.thrust(act[self._port]), self.thrusters.thrust(act[self._stbd])

    def command_thrust(self, port: float, starboard: float) -> None:
        """Command the thrusts (N) the thrusters lag towards (saturated to their limits)."""
        self._ctrl[self._port] = self.thrusters.command(port)
        self._ctrl[self._stbd] = self.thrusters.command(starboard)

    def set_thrust_state(self, port: float, starboard: float) -> None:
        """Set the thrusters' lagged states to the steady states of these thrusts (N)."""
        self._act[self._port] = self.thrusters.command(port)
        self._act[self._stbd] = self.thrusters.command(starboard)

    def apply(self) -> None:
        """Write the hydrodynamic generalized force for the next `mj_step` into qfrc_applied,
        and the velocity now into the history."""
        qv, act, ctrl = self._qvel.tolist(), self._act.tolist(), self._ctrl.tolist()
        port, stbd = self._port, self._stbd
        (fx, fy, fr), (u, v, r) = substep_force(
            self.coefficients, self.thrusters, self._half_decay, self._qpos.tolist()[self._qpsi],
            qv[self._vx], qv[self._vy], qv[self._vr], act[port], act[stbd], ctrl[port],
            ctrl[stbd], None if self._still else self._current, self._dt,
            self._history.tolist(),
        )
        qfrc, history = self._qfrc, self._history
        qfrc[self._vx], qfrc[self._vy], qfrc[self._vr] = fx, fy, fr
        history[0], history[1], history[2], history[3] = 1.0, u, v, r

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics substeps with hydrodynamic forcing at every one."""
        model, data = self.model, self.data
        for _ in range(nstep):
            self.apply()
            mujoco.mj_step(model, data)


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


class BatchDynamics:
    """Hydrodynamic forcing of E vessels of one model and data, in one vectorised update.

    The vessels share one `VesselParams`, and the model holds nothing else with joints,
    actuators or userdata: vessel i owns qpos and dofs [3i, 3i + 3) (x, y, yaw), actuators
    [2i, 2i + 2) (port, starboard) and userdata [4i, 4i + 4) (its history), so that every
    quantity is a strided view of MjData. Each vessel gets exactly the force `substep_force`
    gives it alone (numpy arrays instead of floats).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, params: VesselParams,
                 envs: int, hull_body: int) -> None:
        if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
            raise ValueError(f"BatchDynamics needs MuJoCo's Euler integrator, got integrator "
                             f"{model.opt.integrator}")
        sizes = {"nq": model.nq, "nv": model.nv, "nu": model.nu, "na": model.na,
                 "nuserdata": model.nuserdata}
        expected = {"nq": 3 * envs, "nv": 3 * envs, "nu": 2 * envs, "na": 2 * envs,
                    "nuserdata": HISTORY_SIZE * envs}
        if sizes != expected:
            raise ValueError(f"BatchDynamics needs a model of {envs} vessels and nothing else "
                             f"with state, sizes {expected}; got {sizes}")
        self.model, self.data = model, data
        self.coefficients = HydroCoefficients.from_params(
            params, mass=float(model.body_mass[hull_body]),
            yaw_inertia=float(model.body_inertia[hull_body][2]),
            cg_x=float(model.body_ipos[hull_body][0]),
        )
        self.thrusters = ThrusterLaw.of(params)
        self._qpos = data.qpos.reshape(envs, 3)
        self._qvel = data.qvel.reshape(envs, 3)
        self._warmstart = data.qacc_warmstart.reshape(envs, 3)
        self._act = data.act.reshape(envs, 2)
        self._ctrl = data.ctrl.reshape(envs, 2)
        self._qfrc = data.qfrc_applied.reshape(envs, 3)
        self._history = data.userdata.reshape(envs, HISTORY_SIZE)
        self.current = np.zeros((envs, 2))
        """World-frame current (E, 2) over each vessel (m/s); zero rows are still water."""
        self._dt = float(model.opt.timestep)
        self._half_decay = self.thrusters.half_decay(self._dt)

    def state(self) -> tuple[np.ndarray, ...]:
        """(x, y, psi, u, v, r, T_port, T_stbd), each (E,): pose of the body origin, body
        velocity over ground and lagged thrust."""
        x, y, psi = self._qpos.T
        xd, yd, r = self._qvel.T
        c, s = np.cos(psi), np.sin(psi)
        thrust = self.thrusters.thrust(self._act, np)
        return (x.copy(), y.copy(), psi.copy(), c * xd + s * yd, c * yd - s * xd, r.copy(),
                thrust[:, 0], thrust[:, 1])

    def command_thrust(self, port: np.ndarray, starboard: np.ndarray) -> None:
        """Command the thrusts (E,) (N) the thrusters lag towards (saturated to their limits)."""
        law = self.thrusters
        self._ctrl[:, 0] = law.command(port, np)
        self._ctrl[:, 1] = law.command(starboard, np)

    def set_rest(self, envs: np.ndarray, x: np.ndarray, y: np.ndarray, psi: np.ndarray) -> None:
        """Place vessels ``envs`` at rest at (x, y, psi), thrusters off, history anew."""
        self._qpos[envs] = np.stack([x, y, psi], axis=1)
        self._qvel[envs] = 0.0
        self._warmstart[envs] = 0.0
        self._act[envs] = 0.0
        self._ctrl[envs] = 0.0
        self._history[envs] = 0.0

    def snapshot(self, envs: np.ndarray) -> tuple[np.ndarray, ...]:
        """The MuJoCo state of vessels ``envs``, for `restore`."""
        return (self._qpos[envs], self._qvel[envs], self._act[envs], self._warmstart[envs])

    def restore(self, envs: np.ndarray, state: tuple[np.ndarray, ...]) -> None:
        """Put vessels ``envs`` back into the `snapshot` ``state``."""
        self._qpos[envs], self._qvel[envs], self._act[envs], self._warmstart[envs] = state

    def apply(self, active: np.ndarray | None = None) -> None:
        """Write each vessel's hydrodynamic generalized force for the next `mj_step` into
        qfrc_applied (zero for vessels not ``active``, which keep their history)."""
        xd, yd, r = self._qvel.T
        act, ctrl, history = self._act, self._ctrl, self._history
        current = self.current
        current = None if not current.any() else (current[:, 0], current[:, 1])
        (fx, fy, fr), (u, v, r) = substep_force(
            self.coefficients, self.thrusters, self._half_decay, self._qpos[:, 2], xd, yd, r,
            act[:, 0], act[:, 1], ctrl[:, 0], ctrl[:, 1], current, self._dt, history.T, np,
        )
        qfrc = self._qfrc
        if active is None:
            qfrc[:, 0], qfrc[:, 1], qfrc[:, 2] = fx, fy, fr
            history[:, 0] = 1.0
            history[:, 1], history[:, 2], history[:, 3] = u, v, r
            return
        qfrc[:, 0], qfrc[:, 1], qfrc[:, 2] = fx * active, fy * active, fr * active
        history[active] = np.stack([np.ones_like(u), u, v, r], axis=1)[active]
