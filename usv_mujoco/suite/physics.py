"""The arenas' MuJoCo physics: one environment (dm_control `Physics`) or a batch (`BatchPhysics`).

Both offer `SceneCore` the same accessors, on arrays with a leading environment axis, and both
step the same way: before every substep the vessels' hydrodynamics
(`usv_mujoco.vessel.coupling`), the obstacle bodies glided at the velocities the traffic chose
for the control step, and hull-obstacle contacts noted per environment. The single
environment's vessel runs the coupling in plain floats, a batch's in numpy arrays.

Both pickle, deep-copy (and `Physics.copy`) into a twin that steps on exactly as the original:
MuJoCo's data carries the model and the vessels' coupling history (in ``userdata``); the rest
(the current, the obstacles' velocities for the step, the last contacts) travels beside it, and
every view into the data is made anew for the twin's data.
"""

from __future__ import annotations

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper

from usv_mujoco.suite.arena import (
    GOAL_BODY,
    OBSTACLE_BODIES,
    ArenaIndices,
    build_arena,
    build_batch_arena,
)
from usv_mujoco.suite.core import goal_distance
from usv_mujoco.vessel.coupling import BatchDynamics, VesselDynamics, set_planar_state
from usv_mujoco.vessel.params import VesselParams


def _glide(start: np.ndarray, velocities: np.ndarray, timestep: float, nstep: int) -> np.ndarray:
    """Obstacle positions (nstep, ..., 2) after each substep at constant velocity."""
    times = timestep * np.arange(1, nstep + 1).reshape(-1, *([1] * start.ndim))
    return start + times * velocities


HULL_MATERIAL = "usv_hull"
"""The hull's material, which ``visualize_reward`` colours."""
_KEPT = ("vessel_params", "_current", "obstacle_velocities", "contact_in_last_step",
         "legacy_step", "_hull_rgba")
"""`Physics` attributes that are not derived from MuJoCo's data, kept by copies."""


def make_physics(vessel: VesselParams, has_obstacles: bool = True,
                 physics_timestep: float | None = None) -> Physics:
    """One arena compiled for ``vessel`` at ``physics_timestep`` (s; default the scenes')."""
    model = build_arena(vessel, has_obstacles)
    if physics_timestep is not None:
        model.opt.timestep = physics_timestep
    physics = Physics.from_model(wrapper.MjModel(model))
    physics.configure(vessel)
    return physics


class Physics(mujoco.Physics):
    """One arena's physics with named accessors; `step` applies hydrodynamics every substep."""

    def configure(self, vessel: VesselParams) -> None:
        """Attach the vessel's hydrodynamics (call once after construction)."""
        self.vessel_params = vessel
        self._current = (0.0, 0.0)
        material = self.model.ptr.material(HULL_MATERIAL).id
        self._hull_rgba = self.model.ptr.mat_rgba[material].copy()
        self._bind()

    # -- copies --------------------------------------------------------------------------------
    def __getstate__(self):
        return self.data, {name: getattr(self, name) for name in _KEPT if hasattr(self, name)}

    def __setstate__(self, state) -> None:
        data, kept = state
        super().__setstate__(data)
        self._restore(kept)

    def copy(self, share_model: bool = False) -> Physics:
        """A twin with copied data (and model, unless ``share_model``), as dm_control's."""
        twin = super().copy(share_model=share_model)
        twin._restore(self.__getstate__()[1])
        return twin

    def _restore(self, kept: dict) -> None:
        self.__dict__.update(kept)
        self._bind()  # views into the twin's data; it starts these two arrays anew, so:
        for name in ("obstacle_velocities", "contact_in_last_step"):
            setattr(self, name, np.array(kept[name]))
        self._dynamics.current = self._current

    def _bind(self) -> None:
        model, data = self.model.ptr, self.data.ptr
        self._dynamics = VesselDynamics(model, data, self.vessel_params, self._current)
        self._bound_data = data
        self.index = ArenaIndices.of(model)
        self._mocap_pos = data.mocap_pos
        self._obstacle_rows = self.index.obstacle_mocap[0]
        self._goal_row = int(self.index.goal_mocap[0])
        self.obstacle_velocities = np.zeros((1, len(OBSTACLE_BODIES), 2))
        """Velocity (1, n, 2) the obstacles move at during the present control step (m/s)."""
        self.contact_in_last_step = np.zeros(1, dtype=bool)
        """Whether MuJoCo reported a hull-obstacle contact during the last `step` (1,)."""

    def set_hull_rgba(self, rgba) -> None:
        """Colour the hull's material with ``rgba`` (4 numbers in [0, 1]), or back to its own
        colour with None."""
        material = self.model.ptr.material(HULL_MATERIAL).id
        self.model.ptr.mat_rgba[material] = self._hull_rgba if rgba is None else rgba

    @property
    def dynamics(self) -> VesselDynamics:
        """The vessel's hydrodynamics, bound to this physics' data."""
        if self._bound_data is not self.data.ptr:
            self._bind()
        return self._dynamics

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` substeps: hydrodynamic forcing, obstacles moved, contacts noted."""
        dynamics = self.dynamics
        model, data = self.model.ptr, self.data.ptr
        rows = self._obstacle_rows
        glide = _glide(self._mocap_pos[rows, :2], self.obstacle_velocities[0],
                       model.opt.timestep, nstep)
        contact = False
        with self.check_invalid_state():
            for k in range(nstep):
                dynamics.apply()
                mj.mj_step(model, data)
                self._mocap_pos[rows, :2] = glide[k]
                contact = contact or data.ncon > 0
            mj.mj_kinematics(model, data)  # body poses at the new state, for rendering
        self.contact_in_last_step[0] = contact

    # -- what SceneCore reads and sets (arrays with a leading axis of one environment) --------
    def vessel_state(self) -> tuple[np.ndarray, ...]:
        """(x, y, psi, u, v, r), each (1,): the body origin's pose and body velocity."""
        return tuple(np.array([value]) for value in self.dynamics.state()[:6])

    def place_vessels(self, envs, x, y, psi) -> None:
        """Place the vessel at rest at (x, y, psi), thrusters off."""
        set_planar_state(self.data.ptr, self.dynamics.index, (x[0], y[0], psi[0]))
        self.data.act[:] = 0.0
        self.data.ctrl[:] = 0.0

    def command_thrust(self, port: np.ndarray, starboard: np.ndarray) -> None:
        """Command the thrusts (N) the thrusters lag towards."""
        self.dynamics.command_thrust(float(port[0]), float(starboard[0]))

    def set_currents(self, envs, currents: np.ndarray) -> None:
        """Set the uniform world-frame current (east, north) in m/s."""
        self._current = (float(currents[0][0]), float(currents[0][1]))
        self.dynamics.current = self._current

    def place_goals(self, envs, centres: np.ndarray) -> None:
        """Move the goal rectangle's centre to ``centres[0]`` (x, y)."""
        self._mocap_pos[self._goal_row, :2] = centres[0]

    def place_obstacles(self, envs, positions: np.ndarray) -> None:
        """Place the obstacles at ``positions[0]`` (n, 2)."""
        self._mocap_pos[self._obstacle_rows, :2] = positions[0]

    # -- named accessors -----------------------------------------------------------------------
    def current(self) -> tuple[float, float]:
        """The uniform world-frame current (m/s)."""
        return self._current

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

    def usv_to_goal(self) -> float:
        """Distance from the vessel's centre to the goal rectangle (0 inside it), metres."""
        own, goal = self.usv_position()[None], self.goal_position()[None]
        return float(goal_distance(own, goal)[0])

    def obstacle_positions(self) -> np.ndarray:
        """Obstacle positions (n, 2) in metres (their bodies')."""
        return self._mocap_pos[self._obstacle_rows, :2].copy()

    def goal_position(self) -> np.ndarray:
        """Centre (x, y) of the goal rectangle in metres."""
        return self._mocap_pos[self._goal_row, :2].copy()


class BatchPhysics:
    """E arenas in one MuJoCo model and data (`usv_mujoco.suite.arena`), stepped together."""

    def __init__(self, vessel: VesselParams, envs: int, has_obstacles: bool = True) -> None:
        model = build_batch_arena(vessel, envs, has_obstacles)
        self._attach(mj.MjData(model), vessel, envs)
        self.obstacle_velocities = np.zeros((envs, len(OBSTACLE_BODIES), 2))
        """Velocity (E, n, 2) the obstacles move at during the present control step (m/s)."""
        self.contact_in_last_step = np.zeros(envs, dtype=bool)
        """Whether MuJoCo reported a hull-obstacle contact in each environment (E,)."""
        self._local_obstacles = np.zeros((envs, len(OBSTACLE_BODIES), 2))
        self.active: np.ndarray | None = None
        """Environments that step (E,), None: all; the others' vessels stay exactly as they are
        (their obstacles must be given zero velocity)."""

    def _attach(self, data: mj.MjData, vessel: VesselParams, envs: int) -> None:
        """Bind the indices, the vessels' dynamics and the views to ``data`` and its model."""
        self.model, self.data, self.vessel = data.model, data, vessel
        self.index = ArenaIndices.of(self.model, envs)
        self.dynamics = BatchDynamics(self.model, data, vessel, envs,
                                      int(self.index.hull_body[0]))
        self._obstacle_view = self.index.mocap_view(data.mocap_pos)[:, 1:, :2]

    def __getstate__(self) -> dict:
        state = {name: value for name, value in self.__dict__.items()
                 if name not in ("model", "index", "dynamics", "_obstacle_view")}
        state["current"] = self.dynamics.current
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        current = state.pop("current")
        self.__dict__.update(state)
        self._attach(self.data, self.vessel, len(current))
        self.dynamics.current = current

    @property
    def envs(self) -> int:
        """Number of environments."""
        return self.index.envs

    def step(self, nstep: int) -> None:
        """Advance ``nstep`` substeps of every environment."""
        model, data, index = self.model, self.data, self.index
        glide = _glide(self._local_obstacles, self.obstacle_velocities, model.opt.timestep,
                       nstep)
        contact = np.zeros(self.envs, dtype=bool)
        active = self.active
        frozen = None if active is None or active.all() else np.flatnonzero(~active)
        kept = None if frozen is None else self.dynamics.snapshot(frozen)
        obstacles = self._obstacle_view
        for k in range(nstep):
            self.dynamics.apply(active)
            mj.mj_step(model, data)
            obstacles[...] = glide[k]
            if data.ncon:
                geoms = data.contact.geom[: data.ncon, 0]
                contact[index.geom_env[geoms]] = True
        if frozen is not None:
            self.dynamics.restore(frozen, kept)
            contact[frozen] = False
        self._local_obstacles = glide[-1]
        self.contact_in_last_step = contact

    def vessel_state(self) -> tuple[np.ndarray, ...]:
        """(x, y, psi, u, v, r), each (E,): the body origins' poses and body velocities."""
        return self.dynamics.state()[:6]

    def place_vessels(self, envs, x, y, psi) -> None:
        """Place vessels ``envs`` at rest at (x, y, psi), thrusters off."""
        self.dynamics.set_rest(envs, x, y, psi)

    def command_thrust(self, port: np.ndarray, starboard: np.ndarray) -> None:
        """Command the thrusts (E,) (N) the thrusters lag towards."""
        self.dynamics.command_thrust(port, starboard)

    def set_currents(self, envs, currents: np.ndarray) -> None:
        """Set the world-frame currents (k, 2) of environments ``envs`` (m/s)."""
        self.dynamics.current[envs] = currents

    def place_goals(self, envs, centres: np.ndarray) -> None:
        """Move the goals of environments ``envs`` to ``centres`` (k, 2)."""
        self.data.mocap_pos[self.index.goal_mocap[envs], :2] = centres

    def place_obstacles(self, envs, positions: np.ndarray) -> None:
        """Place the obstacles of environments ``envs`` at ``positions`` (k, n, 2)."""
        self._local_obstacles[envs] = positions
        self.data.mocap_pos[self.index.obstacle_mocap[envs], :2] = positions


__all__ = ["GOAL_BODY", "OBSTACLE_BODIES", "BatchPhysics", "Physics", "make_physics"]
