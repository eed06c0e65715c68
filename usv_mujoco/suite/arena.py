"""The MuJoCo model of E arenas at once, and where each environment's elements sit in it.

A batch of environments is one model: E copies of ``arena.xml`` (vessel, goal, three
obstacles), attached with the prefix ``env<i>/``, so that one ``mj_step`` advances every
vessel. All copies sit at the world origin, where the single environment's arena sits, so that
MuJoCo computes every environment in the same coordinates (the same bits whatever its slot or
the batch size). They do not collide with each other: no geom collides by its contype and
conaffinity; each environment's hull collides with its own obstacles through explicit contact
pairs only. Collision shapes are spheres at the waterline, collided in closed form, and each
environment's contacts are a constraint island of their own. A single environment is the plain
``arena.xml`` (`build_arena`), colliding through contype and conaffinity as authored.

In a scene without obstacles the obstacle bodies wait far outside the arena and collide with
nothing.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from usv_mujoco.suite import constants
from usv_mujoco.vessel.coupling import SLOT
from usv_mujoco.vessel.model import (
    COLLISION_GEOM,
    HISTORY_SIZE,
    HULL_BODY,
    JOINTS,
    THRUSTERS,
    build_spec,
)
from usv_mujoco.vessel.params import VesselParams

OBSTACLE_BODIES = ("obstacle_0", "obstacle_1", "obstacle_2")
"""Mocap bodies of the three obstacles, in order."""
GOAL_BODY = "goal"
"""Mocap body of the goal rectangle."""
CONTACT_SENSOR = "hull_contact"
"""The sensor that counts the hull's contacts."""

ARENA_SLOT = np.dtype([("vessel", SLOT), ("obstacle_mocap", "i8", len(OBSTACLE_BODIES)),
                       ("goal_mocap", "i8"), ("contact_sensor", "i8")])
"""Where one environment's numbers sit in MjData, for the kernels: its vessel's `SLOT`, the
mocap ids of its obstacles and goal, and the sensordata address of its contact count."""


def _arena_spec(vessel: VesselParams, obstacles_collide: bool, visuals: bool) -> mujoco.MjSpec:
    spec = build_spec(vessel, "arena.xml")
    spec.option.timestep = constants.PHYSICS_TIMESTEP_S
    if not obstacles_collide:
        for name in OBSTACLE_BODIES:
            geom = spec.geom(f"{name}_collision")
            geom.contype = geom.conaffinity = 0
    if not visuals:
        _strip_visuals(spec)
    return spec


def _strip_goal(spec: mujoco.MjSpec) -> None:
    """Remove the goal body (a marker the physics never touches: the scene logic holds the goal)
    and the keyframes that list its pose: a fifth of a batch model's bodies."""
    for key in list(spec.keys):
        spec.delete(key)
    spec.delete(spec.body(GOAL_BODY))


def _strip_visuals(spec: mujoco.MjSpec) -> None:
    """Remove what only rendering uses: geoms that collide with nothing (all of them massless
    or on mocap bodies), sites, lights, cameras, materials, textures and meshes."""
    for geom in list(spec.geoms):
        if geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
        else:
            geom.material = ""
    for element in (*spec.sites, *spec.lights, *spec.cameras, *spec.materials, *spec.textures,
                    *spec.meshes):
        spec.delete(element)


_OPTIONS = ("timestep", "integrator", "gravity", "jacobian", "disableflags", "enableflags",
            "solver", "iterations", "tolerance", "cone")
"""The physics options the batch model takes from the vessel's model."""


def _prefix(env: int, envs: int | None) -> str:
    return "" if envs is None else f"env{env}/"


def build_arena(vessel: VesselParams, obstacles_collide: bool = True) -> mujoco.MjModel:
    """The compiled model of one arena for ``vessel`` at the scenes' physics timestep."""
    return _arena_spec(vessel, obstacles_collide, visuals=True).compile()


def build_batch_arena(vessel: VesselParams, envs: int,
                      obstacles_collide: bool = True) -> mujoco.MjModel:
    """The compiled model of ``envs`` co-located arenas for ``vessel``, without what only
    rendering needs (a batch is not rendered: ``mj_step`` is a quarter cheaper) and without the
    goal bodies (another tenth)."""
    parent = mujoco.MjSpec()
    first = _arena_spec(vessel, obstacles_collide, visuals=False)
    for name in _OPTIONS:  # the vessel's physics options, which attaching does not carry
        setattr(parent.option, name, getattr(first.option, name))
    collision_geoms = (COLLISION_GEOM, *(f"{name}_collision" for name in OBSTACLE_BODIES))
    for env in range(envs):
        child = first if env == 0 else _arena_spec(vessel, obstacles_collide, visuals=False)
        _strip_goal(child)
        child.nuserdata = 0  # the parent holds every vessel's history
        for name in collision_geoms:
            geom = child.geom(name)  # None where an obstacle collides with nothing (stripped)
            if geom is not None:
                geom.contype = geom.conaffinity = 0
        parent.attach(child, frame=parent.worldbody.add_frame(), prefix=_prefix(env, envs))
        if obstacles_collide:
            for name in OBSTACLE_BODIES:
                parent.add_pair(geomname1=f"{_prefix(env, envs)}{COLLISION_GEOM}",
                                geomname2=f"{_prefix(env, envs)}{name}_collision")
    parent.nuserdata = HISTORY_SIZE * envs
    return parent.compile()


@dataclasses.dataclass(frozen=True)
class ArenaIndices:
    """Where each of E environments' elements sit in the compiled model and its data."""

    qpos: np.ndarray
    """qpos addresses (E, 3) of each vessel's (x, y, yaw)."""
    dof: np.ndarray
    """dof addresses (E, 3) of each vessel's (x, y, yaw)."""
    actuators: np.ndarray
    """Actuator ids (E, 2) of each vessel's (port, starboard) thrusters."""
    history: np.ndarray
    """userdata addresses (E, 4) of each vessel's coupling history."""
    obstacle_mocap: np.ndarray
    """Mocap ids (E, 3) of each environment's obstacles."""
    goal_mocap: np.ndarray
    """Mocap id (E,) of each environment's goal (-1: a batch model, which has none)."""
    hull_body: np.ndarray
    """Body id (E,) of each vessel's hull."""
    contact_sensor: np.ndarray
    """sensordata address (E,) of each hull's contact count."""

    @classmethod
    def of(cls, model: mujoco.MjModel, envs: int | None = None) -> ArenaIndices:
        """The indices of `build_arena`'s model (``envs=None``) or `build_batch_arena`'s."""
        prefixed = envs
        envs = 1 if envs is None else envs

        def ids(kind, names) -> np.ndarray:
            return np.array([[kind(f"{_prefix(e, prefixed)}{n}").id for n in names]
                             for e in range(envs)])

        joints = [[model.joint(f"{_prefix(e, prefixed)}{n}") for n in JOINTS]
                  for e in range(envs)]
        goals = (model.body_mocapid[ids(model.body, (GOAL_BODY,))[:, 0]] if prefixed is None
                 else np.full(envs, -1))
        return cls(
            qpos=np.array([[int(j.qposadr[0]) for j in row] for row in joints]),
            dof=np.array([[int(j.dofadr[0]) for j in row] for row in joints]),
            actuators=ids(model.actuator, THRUSTERS),
            history=HISTORY_SIZE * np.arange(envs)[:, None] + np.arange(HISTORY_SIZE),
            obstacle_mocap=model.body_mocapid[ids(model.body, OBSTACLE_BODIES)],
            goal_mocap=goals,
            hull_body=ids(model.body, (HULL_BODY,))[:, 0],
            contact_sensor=np.array([model.sensor_adr[model.sensor(
                f"{_prefix(e, prefixed)}{CONTACT_SENSOR}").id] for e in range(envs)]),
        )

    def slots(self) -> np.ndarray:
        """The `ARENA_SLOT` records (E,) of the environments."""
        slots = np.zeros(self.envs, ARENA_SLOT)
        vessel = slots["vessel"]
        vessel["qpos"], vessel["dof"], vessel["actuator"] = self.qpos, self.dof, self.actuators
        vessel["history"] = self.history[:, 0]
        slots["vessel"] = vessel
        slots["obstacle_mocap"], slots["goal_mocap"] = self.obstacle_mocap, self.goal_mocap
        slots["contact_sensor"] = self.contact_sensor
        return slots

    @property
    def envs(self) -> int:
        """Number of environments."""
        return len(self.qpos)
