"""The arenas' MuJoCo physics: E environments in one dm_control `Physics` (E = 1: one arena).

`make_physics` compiles one arena (``arena.xml`` with its visuals, for a single environment
that renders) or E co-located arenas (`usv_mujoco.suite.arena`, for a batch). Either way the
same compiled `substeps` kernel advances them: before every MuJoCo step the vessels'
hydrodynamic forces (`usv_mujoco.vessel.coupling`), after it the obstacle bodies glided at the
velocities their traffic chose for the control step and each hull's contact count read from
its contact sensor. The kernel calls MuJoCo's C ``mj_step`` itself, so a control step makes one
call from Python.

`ArenaPhysics` is the seam between the scene logic (`usv_mujoco.suite.core`) and the physics:
what the scene logic reads and writes. A physics pickles, deep-copies (and `Physics.copy`) into
a twin that steps on exactly as the original: MuJoCo's data carries the model and the vessels'
coupling history (in ``userdata``); the currents, the obstacles' velocities for the step and
the last contacts travel beside it.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from numba import njit

from usv_mujoco.suite.arena import (
    GOAL_BODY,
    OBSTACLE_BODIES,
    ArenaIndices,
    build_arena,
    build_batch_arena,
)
from usv_mujoco.vessel.coupling import (
    BAD_STATE_CODES,
    HISTORY_SIZE,
    DataArrays,
    Forcing,
    apply_forces,
    bad_state_count,
    check_model,
    rigid_body_coefficients,
)
from usv_mujoco.vessel.native import address, mj_step
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.thrusters import ThrusterLaw, state_command
from usv_mujoco.vessel.weather import WeatherArrays

HULL_MATERIAL = "usv_hull"
"""The hull's material, which ``visualize_reward`` colours."""
_KEPT = ("vessel_params", "currents", "weather", "obstacle_velocities",
         "contact_in_last_step", "_hull_rgba")
"""`Physics` attributes that are not derived from MuJoCo's data, kept by copies."""
STABLE = -2
"""`substeps` status: the physics of every environment stayed valid."""
UNSTABLE = -1
"""`substeps` status: MuJoCo had to reset a bad state, in no environment in particular (a
status >= 0 names the environment whose force blew up)."""


class KernelPhysics(NamedTuple):
    """What the compiled kernels take of E arenas' physics (`ArenaPhysics.kernel_arguments`)."""

    model_address: int
    data_address: int
    forcing: Forcing
    """The vessels' hydrodynamic forcing (hull, thrusters, timestep, `SLOT`s, currents)."""
    data: DataArrays
    """MjData's arrays the forcing reads and writes."""
    warmstart: np.ndarray
    """MjData's ``qacc_warmstart``."""
    mocap_pos: np.ndarray
    sensordata: np.ndarray
    bad: np.ndarray
    """`BAD_STATE_CODES`."""
    slots: np.ndarray
    """Each arena's `ARENA_SLOT` (E,)."""
    obstacle_velocities: np.ndarray
    """As `ArenaPhysics.obstacle_velocities` (E, n, 2)."""
    contacts: np.ndarray
    """As `ArenaPhysics.contact_in_last_step` (E,)."""


class ArenaPhysics(Protocol):
    """What the scene logic needs of the physics of its E environments: the arrays its compiled
    kernels read and write (`kernel_arguments`), and what travels beside them."""

    vessel_params: VesselParams
    currents: np.ndarray
    """World-frame current (E, 2) over each vessel (m/s)."""
    weather: WeatherArrays
    """The wind and the sea over each vessel (calm unless `set_weather` set them)."""
    obstacle_velocities: np.ndarray
    """Velocities (E, n, 2) the obstacles glide at during the present control step (m/s)."""
    contact_in_last_step: np.ndarray
    """Whether a hull touched an obstacle during the last control step (E,)."""
    envs: int
    """Number of arenas E."""

    def kernel_arguments(self) -> KernelPhysics:
        """What the kernels (`substeps`) take: views of MjData and of the arrays above."""

    def set_weather(self, envs, weathers) -> None:
        """Start environments ``envs``' wind and sea anew: for each, the arguments of
        `WeatherArrays.set` after the vessel's index (mean wind, gust rows, wave rows)."""


def make_physics(vessel: VesselParams, envs: int | None = None, has_obstacles: bool = True,
                 physics_timestep: float | None = None) -> Physics:
    """One arena (``envs=None``, with visuals) or ``envs`` arenas in one model, compiled for
    ``vessel`` at ``physics_timestep`` (s; default the scenes')."""
    model = (build_arena(vessel, has_obstacles) if envs is None
             else build_batch_arena(vessel, envs, has_obstacles))
    if physics_timestep is not None:
        model.opt.timestep = physics_timestep
    physics = Physics.from_model(wrapper.MjModel(model))
    physics.configure(vessel, envs)
    return physics


@njit(cache=True, nogil=True)
def substeps(physics, nstep, active) -> int:
    """``nstep`` MuJoCo steps of the ``active`` environments of ``physics`` (`KernelPhysics`):
    hydrodynamic forces before each, obstacles glided and contacts counted after each. The
    others stay exactly as they were. Returns `STABLE`, or the environment whose state blew up
    (`UNSTABLE`: none in particular)."""
    forcing, data, slots = physics.forcing, physics.data, physics.slots
    vessels, qpos, qvel, act = forcing.slots, data.qpos, data.qvel, data.act
    mocap_pos, warmstart = physics.mocap_pos, physics.warmstart
    obstacle_velocities, contacts = physics.obstacle_velocities, physics.contacts
    envs = len(slots)
    # What MuJoCo's step changes of a vessel that does not step, put back after it.
    frozen_qpos, frozen_qvel, frozen_warmstart = (np.empty((envs, 3)), np.empty((envs, 3)),
                                                  np.empty((envs, 3)))
    frozen_act = np.empty((envs, 2))
    starts = np.empty(obstacle_velocities.shape)
    for i in range(envs):
        slot, vessel = slots[i], vessels[i]
        contacts[i] = False
        for k in range(len(slot.obstacle_mocap)):
            for axis in range(2):
                starts[i, k, axis] = mocap_pos[slot.obstacle_mocap[k], axis]
        if not active[i]:
            for k in range(3):
                frozen_qpos[i, k] = qpos[vessel.qpos[k]]
                frozen_qvel[i, k] = qvel[vessel.dof[k]]
                frozen_warmstart[i, k] = warmstart[vessel.dof[k]]
            for k in range(2):
                frozen_act[i, k] = act[vessel.actuator[k]]
    before = bad_state_count(data.warnings, physics.bad)
    for step in range(nstep):
        blown = apply_forces(forcing, data, active)
        if blown >= 0:
            return blown
        mj_step(physics.model_address, physics.data_address)
        if bad_state_count(data.warnings, physics.bad) != before:
            return UNSTABLE
        glide = forcing.dt * (step + 1)
        for i in range(envs):
            slot = slots[i]
            if not active[i]:
                continue
            for k in range(len(slot.obstacle_mocap)):
                for axis in range(2):
                    mocap_pos[slot.obstacle_mocap[k], axis] = (
                        starts[i, k, axis] + glide * obstacle_velocities[i, k, axis])
            if physics.sensordata[slot.contact_sensor] > 0.0:
                contacts[i] = True
    for i in range(envs):
        if not active[i]:
            vessel = vessels[i]
            for k in range(3):
                qpos[vessel.qpos[k]] = frozen_qpos[i, k]
                qvel[vessel.dof[k]] = frozen_qvel[i, k]
                warmstart[vessel.dof[k]] = frozen_warmstart[i, k]
            for k in range(2):
                act[vessel.actuator[k]] = frozen_act[i, k]
    return STABLE


@njit(cache=True)
def place_vessel(vessel, data, warmstart, pose: tuple[float, float, float]) -> None:
    """Put one vessel (its `SLOT`) at rest at ``pose`` (x m, y m, psi rad), thrusters off,
    coupling history anew (``data``: `DataArrays`, ``warmstart``: MjData's
    ``qacc_warmstart``)."""
    qpos, qvel, act, ctrl, userdata = data.qpos, data.qvel, data.act, data.ctrl, data.userdata
    x, y, psi = pose
    qpos[vessel.qpos[0]], qpos[vessel.qpos[1]], qpos[vessel.qpos[2]] = x, y, psi
    for k in range(3):
        qvel[vessel.dof[k]] = 0.0
        warmstart[vessel.dof[k]] = 0.0
    for k in range(2):
        act[vessel.actuator[k]] = 0.0
        ctrl[vessel.actuator[k]] = 0.0
    for k in range(HISTORY_SIZE):
        userdata[vessel.history + k] = 0.0


@njit(cache=True)
def _place_vessels(physics, envs, x, y, psi) -> None:
    for j in range(len(envs)):
        place_vessel(physics.forcing.slots[envs[j]], physics.data, physics.warmstart,
                     (x[j], y[j], psi[j]))


def raise_unstable(status: int) -> None:
    """`control.PhysicsError` for a `substeps` status other than `STABLE`, naming the
    environment."""
    where = "an environment" if status == UNSTABLE else f"environment {status}"
    raise control.PhysicsError(
        f"the physics of {where} became invalid (NaN, inf or huge values in its forces or "
        f"state); check the vessel's parameters and the current")


class Physics(mujoco.Physics):
    """E arenas' physics with named accessors; `step` applies hydrodynamics every substep."""

    def configure(self, vessel: VesselParams, envs: int | None = None) -> None:
        """Attach the vessel's hydrodynamics (call once after construction); ``envs``: the
        number of arenas of a batch model, None for the single arena."""
        check_model(self.model.ptr)
        self.vessel_params = vessel
        self._prefixed = envs
        count = 1 if envs is None else envs
        self.currents = np.zeros((count, 2))
        self.weather = WeatherArrays(vessel, count)
        self.obstacle_velocities = np.zeros((count, len(OBSTACLE_BODIES), 2))
        self.contact_in_last_step = np.zeros(count, dtype=bool)
        if envs is None:
            material = self.model.ptr.material(HULL_MATERIAL).id
            self._hull_rgba = self.model.ptr.mat_rgba[material].copy()
        self._bind()

    # -- copies --------------------------------------------------------------------------------
    def __getstate__(self):
        kept = {name: getattr(self, name) for name in _KEPT if hasattr(self, name)}
        return self.data, {**kept, "_prefixed": self._prefixed}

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
        self.__dict__.update({name: np.array(value) if isinstance(value, np.ndarray)
                              else value.copy() if isinstance(value, WeatherArrays) else value
                              for name, value in kept.items()})
        self._bind()

    def _bind(self) -> None:
        model, data = self.model.ptr, self.data.ptr
        self.index = ArenaIndices.of(model, self._prefixed)
        self._slots = self.index.slots()
        hull_body = int(self.index.hull_body[0])
        self._hull = rigid_body_coefficients(model, self.vessel_params, hull_body).record
        self._thrusters = ThrusterLaw.of(self.vessel_params).record
        self._bound_data = data
        forcing = Forcing(self._hull, self._thrusters, float(model.opt.timestep),
                          self._slots["vessel"], self.currents, self.weather.record())
        self._arguments = KernelPhysics(
            address(model), address(data), forcing, DataArrays.of(data), data.qacc_warmstart,
            data.mocap_pos, data.sensordata, BAD_STATE_CODES, self._slots,
            self.obstacle_velocities, self.contact_in_last_step)

    @property
    def envs(self) -> int:
        """Number of arenas."""
        return self.index.envs

    def kernel_arguments(self) -> KernelPhysics:
        """What the kernels take (`ArenaPhysics.kernel_arguments`)."""
        if self._bound_data is not self.data.ptr:
            self._bind()
        return self._arguments

    def set_weather(self, envs, weathers) -> None:
        """`ArenaPhysics.set_weather`."""
        for env, weather in zip(envs, weathers, strict=True):
            self.weather.set(int(env), *weather)
        arguments, weather = self.kernel_arguments(), self.weather.record()
        if any(new is not old for new, old in zip(weather, arguments.forcing.weather,
                                                      strict=True)):
            self._arguments = arguments._replace(  # the kernels' held arguments are made anew
                forcing=arguments.forcing._replace(weather=weather))

    def set_hull_rgba(self, rgba) -> None:
        """Colour the hull's material with ``rgba`` (4 numbers in [0, 1]), or back to its own
        colour with None (the single arena only)."""
        material = self.model.ptr.material(HULL_MATERIAL).id
        self.model.ptr.mat_rgba[material] = self._hull_rgba if rgba is None else rgba

    def step(self, nstep: int = 1, active: np.ndarray | None = None) -> None:
        """Advance ``nstep`` substeps of the ``active`` environments (default all):
        hydrodynamic forcing, obstacles moved, contacts noted; the others stay as they are."""
        active = np.ones(self.envs, bool) if active is None else active
        status = substeps(self.kernel_arguments(), int(nstep), active)
        if status != STABLE:
            raise_unstable(status)
        mj.mj_kinematics(self.model.ptr, self.data.ptr)  # body poses at the new state

    # -- what the scene logic reads and sets ----------------------------------------------------
    def place_vessels(self, envs, x, y, psi) -> None:
        """Place vessels ``envs`` at rest at (x, y, psi), thrusters off, history anew."""
        _place_vessels(self.kernel_arguments(), np.asarray(envs, np.int64),
                       *(np.asarray(a, float) for a in (x, y, psi)))

    def command_thrust(self, port: np.ndarray, starboard: np.ndarray) -> None:
        """Command the thrusts (E,) (N) the thrusters lag towards (saturated to their limits)."""
        law = self._thrusters[0]
        for i, (p, s) in enumerate(zip(port, starboard, strict=True)):
            self.data.ctrl[self.index.actuators[i]] = (state_command(law, float(p)),
                                                       state_command(law, float(s)))

    def place_obstacles(self, envs, positions: np.ndarray) -> None:
        """Place the obstacles of environments ``envs`` at ``positions`` (k, n, 2)."""
        self.data.mocap_pos[self.index.obstacle_mocap[envs], :2] = positions

    # -- named accessors (environment 0) -------------------------------------------------------
    def current(self) -> tuple[float, float]:
        """The uniform world-frame current (m/s)."""
        return tuple(self.currents[0].tolist())

    def usv_position(self) -> np.ndarray:
        """Vessel position (x, y) in metres."""
        return self.data.qpos[self.index.qpos[0, :2]].copy()

    def usv_heading(self) -> float:
        """Vessel heading psi (rad, counter-clockwise from east)."""
        return float(self.data.qpos[self.index.qpos[0, 2]])

    def obstacle_positions(self) -> np.ndarray:
        """Obstacle positions (n, 2) in metres (their bodies')."""
        return self.data.mocap_pos[self.index.obstacle_mocap[0], :2].copy()

    def goal_position(self) -> np.ndarray:
        """Centre (x, y) of the goal rectangle in metres."""
        row = int(self.index.goal_mocap[0])
        if row < 0:
            raise ValueError("a batch's model has no goal bodies: its goals are the scene "
                             "logic's (BatchEnvironment.core.goals)")
        return self.data.mocap_pos[row, :2].copy()


__all__ = ["GOAL_BODY", "OBSTACLE_BODIES", "ArenaPhysics", "Physics", "make_physics"]


class Part(NamedTuple):
    """A sub-batch: the physics of environments ``first`` .. ``stop - 1`` of a scene."""

    physics: ArenaPhysics
    first: int
    stop: int


def parts(physics: Sequence[ArenaPhysics]) -> tuple[Part, ...]:
    """The `Part` of each of ``physics``, which hold consecutive environments in order."""
    bounds, first = [], 0
    for part in physics:
        bounds.append(Part(part, first, first + part.envs))
        first += part.envs
    return tuple(bounds)


def by_part(envs: np.ndarray, physics: Sequence[Part]) -> list[np.ndarray]:
    """The ``envs`` of each of ``physics``' parts, in their order (a pass in Python: a step
    restarts a few, where numpy's masks of each part cost microseconds each)."""
    if len(physics) == 1:
        return [envs]
    stops, mine = [part.stop for part in physics], [[] for _ in physics]
    for env in envs.tolist():
        mine[bisect.bisect_right(stops, env)].append(env)
    return [np.array(ids, dtype=np.int64) for ids in mine]
