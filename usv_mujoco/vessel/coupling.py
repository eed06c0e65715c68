"""Coupling Fossen's hydrodynamics to MuJoCo, one physics substep at a time.

MuJoCo integrates the rigid body (mass and yaw inertia from the compiled MJCF), the thrusters
(actuators with a first-order lag and saturation) and contacts. Before every `mujoco.mj_step`,
`VesselDynamics.apply` writes the hydrodynamic generalized force into ``qfrc_applied``: the
force that makes MuJoCo's semi-implicit Euler update land exactly on the body velocity given by
`hydrodynamics.step_body_velocity` (added mass, Coriolis and Munk terms, damping, current),
less the thrust MuJoCo applies itself. Contact impulses come on top, as they should.

Why not add M_A to MuJoCo's mass matrix: the matrix of a slide-slide-hinge body is stored
pruned (no x-y entry for a rotated, anisotropic added-mass block) and joint armature cannot make
surge and sway differ. Why not a force from the continuous equations: an explicit first-order
update of the velocity-dependent Coriolis terms lets undamped energy drift by percent over tens
of seconds; the midpoint update in `hydrodynamics` conserves it exactly.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from usv_mujoco.vessel.hydrodynamics import HydroCoefficients, step_body_velocity
from usv_mujoco.vessel.model import VesselIndices
from usv_mujoco.vessel.params import VesselParams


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
        )
        port_site = model.actuator_trnid[self.index.actuators[0], 0]
        self.lever_arm_m = float(model.site_pos[port_site][1])
        """Half the thruster spacing (m), read from the compiled thruster sites."""
        self.current = current
        self._qx, self._qy, self._qpsi = (int(i) for i in self.index.qpos)
        self._vx, self._vy, self._vr = (int(i) for i in self.index.dof)
        self._port, self._stbd = (int(i) for i in self.index.actuators)
        # MjData hands out the same array objects every time: keep them for the hot loop.
        self._qpos, self._qvel, self._act = data.qpos, data.qvel, data.act
        self._qfrc = data.qfrc_applied
        self._dt = float(model.opt.timestep)

    @property
    def current(self) -> tuple[float, float]:
        """Uniform ocean current over ground, world frame (east, north) in m/s."""
        return self._current

    @current.setter
    def current(self, value: tuple[float, float]) -> None:
        self._current = as_current(value)

    def pose(self) -> tuple[float, float, float]:
        """Position (x m, y m) and heading psi (rad)."""
        q = self._qpos.tolist()
        return q[self._qx], q[self._qy], q[self._qpsi]

    def body_velocity(self) -> tuple[float, float, float]:
        """Body-frame velocity over ground (u m/s, v m/s, r rad/s)."""
        psi = self._qpos.tolist()[self._qpsi]
        c, s = math.cos(psi), math.sin(psi)
        qv = self._qvel.tolist()
        xd, yd = qv[self._vx], qv[self._vy]
        return c * xd + s * yd, -s * xd + c * yd, qv[self._vr]

    def thrust(self) -> tuple[float, float]:
        """Present (lagged) thrust of the port and starboard thrusters (N)."""
        act = self._act.tolist()
        return act[self._port], act[self._stbd]

    def apply(self) -> None:
        """Write the hydrodynamic generalized force for the next `mj_step` into qfrc_applied."""
        qv = self._qvel.tolist()
        act = self._act.tolist()
        psi = self._qpos.tolist()[self._qpsi]
        xd, yd, r = qv[self._vx], qv[self._vy], qv[self._vr]
        c, s = math.cos(psi), math.sin(psi)
        u, v = c * xd + s * yd, -s * xd + c * yd
        t_port, t_stbd = act[self._port], act[self._stbd]
        surge_thrust = t_port + t_stbd
        yaw_moment = self.lever_arm_m * (t_stbd - t_port)
        dt = self._dt
        coeffs = self.coefficients
        u1, v1, r1 = step_body_velocity(
            coeffs, u, v, r, psi, (surge_thrust, 0.0, yaw_moment), self._current, dt
        )
        psi1 = psi + dt * r1
        c1, s1 = math.cos(psi1), math.sin(psi1)
        m = coeffs.mass
        qfrc = self._qfrc
        qfrc[self._vx] = m * ((c1 * u1 - s1 * v1) - xd) / dt - c * surge_thrust
        qfrc[self._vy] = m * ((s1 * u1 + c1 * v1) - yd) / dt - s * surge_thrust
        qfrc[self._vr] = coeffs.yaw_inertia * (r1 - r) / dt - yaw_moment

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
    """Place the vessel at (x m, y m, psi rad) moving at body velocity (u, v, r)."""
    x, y, psi = pose
    u, v, r = body_velocity
    c, s = math.cos(psi), math.sin(psi)
    data.qpos[index.qpos] = (x, y, psi)
    data.qvel[index.dof] = (c * u - s * v, s * u + c * v, r)


def as_current(value: object) -> tuple[float, float]:
    """Validate a current given as two numbers (east, north) in m/s."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"current must be two finite numbers (east, north) in m/s, got {value!r}")
    return float(arr[0]), float(arr[1])
