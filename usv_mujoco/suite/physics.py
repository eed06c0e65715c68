"""The arena's MuJoCo physics with named accessors for the task (dm_control `Physics`).

`Physics.step` applies the vessel's hydrodynamics before every substep
(`usv_mujoco.vessel.coupling`), glides the obstacle bodies at the velocities the traffic chose
for the control step, and notes hull-obstacle contacts.
"""

from __future__ import annotations

import math

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper

from usv_mujoco.suite import scene
from usv_mujoco.vessel.coupling import VesselDynamics, as_current, set_planar_state
from usv_mujoco.vessel.model import build_model
from usv_mujoco.vessel.params import VesselParams

OBSTACLE_BODIES = ("obstacle_0", "obstacle_1", "obstacle_2")
"""Mocap bodies of the three obstacles, in order."""
GOAL_BODY = "goal"
"""Mocap body of the goal rectangle."""


def make_physics(vessel: VesselParams) -> Physics:
    """The arena compiled for ``vessel`` at the scenes' physics timestep."""
    model = build_model(vessel, "arena.xml", physics_timestep=scene.PHYSICS_TIMESTEP_S)
    physics = Physics.from_model(wrapper.MjModel(model))
    physics.configure(vessel)
    return physics


class Physics(mujoco.Physics):
    """The arena's physics with named accessors; `step` applies hydrodynamics every substep."""

    def configure(self, vessel: VesselParams, current: tuple[float, float] = (0.0, 0.0)) -> None:
        """Attach the vessel's hydrodynamics (call once after construction)."""
        self.vessel_params = vessel
        self._current = as_current(current)
        self._bind()

    def _bind(self) -> None:
        model, data = self.model.ptr, self.data.ptr
        self._dynamics = VesselDynamics(model, data, self.vessel_params, self._current)
        self._bound_data = data
        ids = [int(model.body_mocapid[model.body(name).id]) for name in OBSTACLE_BODIES]
        if ids != list(range(ids[0], ids[0] + len(ids))):
            raise ValueError(f"obstacle bodies must be consecutive mocap bodies, got ids {ids}")
        self._goal_mocap = int(model.body_mocapid[model.body(GOAL_BODY).id])
        self._mocap_pos = data.mocap_pos
        self._obstacle_rows = slice(ids[0], ids[0] + len(ids))
        self._obstacle_xy = data.mocap_pos[self._obstacle_rows, :2]
        """A view of the obstacles' mocap (x, y): writes move the bodies."""
        self.obstacle_velocities = np.zeros((len(ids), 2))
        """Velocity (n, 2) the obstacles move at during the present control step (m/s)."""
        self._glide_velocity = np.zeros_like(data.mocap_pos)
        self._substep_times: dict[int, np.ndarray] = {}
        """Times (s) of the substeps of a step of n substeps, by n, shaped for broadcasting."""
        self.contact_in_last_step = False
        """Whether MuJoCo reported a hull-obstacle contact during the last `step`."""

    @property
    def dynamics(self) -> VesselDynamics:
        """The vessel's hydrodynamics, bound to this physics' data."""
        if self._bound_data is not self.data.ptr:
            self._bind()
        return self._dynamics

    def set_current(self, current: tuple[float, float]) -> None:
        """Set the uniform world-frame current (m/s)."""
        self._current = as_current(current)
        self.dynamics.current = self._current

    def current(self) -> tuple[float, float]:
        """The uniform world-frame current (m/s)."""
        return self._current

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` substeps: hydrodynamic forcing, obstacles moved, contacts noted."""
        dynamics = self.dynamics
        model, data = self.model.ptr, self.data.ptr
        mocap = self._mocap_pos
        # Obstacle bodies glide at constant velocity through the substeps: precompute them all.
        velocity = self._glide_velocity
        velocity[self._obstacle_rows, :2] = self.obstacle_velocities
        times = self._substep_times.get(nstep)
        if times is None:
            times = model.opt.timestep * np.arange(1, nstep + 1)[:, None, None]
            self._substep_times[nstep] = times
        glide = mocap + times * velocity
        contact = False
        with self.check_invalid_state():
            for k in range(nstep):
                dynamics.apply()
                mj.mj_step(model, data)
                np.copyto(mocap, glide[k])
                contact = contact or data.ncon > 0
            mj.mj_kinematics(model, data)  # body poses at the new state, for rendering
        self.contact_in_last_step = contact

    def usv_position(self) -> np.ndarray:
        """Vessel position (x, y) in metres."""
        x, y, _ = self.dynamics.pose()
        return np.array([x, y])

    def usv_heading(self) -> float:
        """Vessel heading psi (rad, counter-clockwise from east)."""
        return self.dynamics.pose()[2]

    def usv_body_velocity(self) -> np.ndarray:
        """Body-frame velocity over ground (u m/s, v m/s, r rad/s)."""
        return np.array(self.dynamics.body_velocity())

    def set_usv_pose(self, x: float, y: float, psi: float) -> None:
        """Place the vessel at rest at (x, y) with heading psi."""
        set_planar_state(self.data.ptr, self.dynamics.index, (x, y, psi))

    def obstacle_positions(self) -> np.ndarray:
        """True obstacle positions (n, 2) in metres."""
        return self._obstacle_xy.copy()

    def set_obstacle_positions(self, positions: np.ndarray) -> None:
        """Place the obstacles at ``positions`` (n, 2)."""
        self._obstacle_xy[:] = positions

    def goal_position(self) -> np.ndarray:
        """Centre (x, y) of the goal rectangle in metres."""
        return self._mocap_pos[self._goal_mocap, :2].copy()

    def set_goal_position(self, centre: np.ndarray) -> None:
        """Move the goal rectangle's centre to ``centre`` (x, y)."""
        self._mocap_pos[self._goal_mocap, :2] = centre

    def usv_to_goal(self) -> float:
        """Distance from the vessel's centre to the goal rectangle (0 inside it), metres."""
        x, y, _ = self.dynamics.pose()
        gx, gy = self._mocap_pos[self._goal_mocap, :2].tolist()
        dx = abs(x - gx) - 0.5 * scene.GOAL_SIZE_M[0]
        dy = abs(y - gy) - 0.5 * scene.GOAL_SIZE_M[1]
        return math.hypot(max(dx, 0.0), max(dy, 0.0))

    def obstacle_distances(self) -> np.ndarray:
        """Centre distances (n,) from the vessel to each obstacle, metres."""
        return np.linalg.norm(self.obstacle_positions() - self.usv_position(), axis=1)
