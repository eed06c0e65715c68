"""The MuJoCo model of E arenas at once, and where each environment's elements sit in it.

A batch of environments is one model: E copies of ``arena.xml`` (vessel, goal, three
obstacles), attached with the prefix ``env<i>/`` on a grid `ENV_SPACING_M` apart, so that one
``mj_step`` advances every vessel. The vessel's joints measure its motion from its copy's
origin, so positions and velocities (qpos, qvel) are the arena's own; only the mocap bodies
(goal, obstacles) are placed in world coordinates, offset by `ArenaIndices.offsets`. Collision
shapes are spheres at the waterline, collided in closed form, and MuJoCo solves the contacts of
each environment as a separate constraint island. A single environment is the plain
``arena.xml`` (E = 1, no prefix, no offset).

In a scene without obstacles the obstacle bodies wait far outside the arena and collide with
nothing, so that they cannot touch another environment's copy either.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from usv_mujoco.suite import scene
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
ENV_SPACING_M = 50.0
"""Distance between two environments' copies in a batch model (m): more than an arena (20 m)
and what a vessel can travel past its edge before the episode ends."""


def _arena_spec(vessel: VesselParams, obstacles_collide: bool, visuals: bool) -> mujoco.MjSpec:
    spec = build_spec(vessel, "arena.xml")
    spec.option.timestep = scene.PHYSICS_TIMESTEP_S
    if not obstacles_collide:
        for name in OBSTACLE_BODIES:
            geom = spec.geom(f"{name}_collision")
            geom.contype = geom.conaffinity = 0
    if not visuals:
        _strip_visuals(spec)
    return spec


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


def _prefix(env: int, envs: int) -> str:
    return "" if envs == 1 else f"env{env}/"


def grid_offsets(envs: int) -> np.ndarray:
    """World offsets (E, 2) of the environments' copies: a square grid, env 0 at the origin."""
    columns = math.ceil(math.sqrt(envs))
    index = np.arange(envs)
    return ENV_SPACING_M * np.stack([index % columns, index // columns], axis=1).astype(float)


def build_arena(vessel: VesselParams, envs: int = 1, obstacles_collide: bool = True,
                visuals: bool = True) -> mujoco.MjModel:
    """The compiled model of ``envs`` arenas for ``vessel`` at the scenes' physics timestep;
    ``visuals=False`` leaves out everything only rendering needs (a batch is not rendered),
    which makes ``mj_step`` a quarter cheaper and changes no dynamics."""
    if envs == 1:
        return _arena_spec(vessel, obstacles_collide, visuals).compile()
    parent = mujoco.MjSpec()
    first = _arena_spec(vessel, obstacles_collide, visuals)
    parent.option.timestep = first.option.timestep
    parent.option.integrator = first.option.integrator
    parent.option.gravity = first.option.gravity
    for env, (x, y) in enumerate(grid_offsets(envs)):
        child = first if env == 0 else _arena_spec(vessel, obstacles_collide, visuals)
        child.nuserdata = 0  # the parent holds every vessel's history
        frame = parent.worldbody.add_frame(pos=[x, y, 0.0])
        parent.attach(child, frame=frame, prefix=_prefix(env, envs))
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
    """Mocap id (E,) of each environment's goal."""
    offsets: np.ndarray
    """World offset (E, 2) of each environment's copy (m)."""
    geom_env: np.ndarray
    """The environment (ngeom,) each geom belongs to (-1: none)."""
    hull_body: np.ndarray
    """Body id (E,) of each vessel's hull."""

    @classmethod
    def of(cls, model: mujoco.MjModel, envs: int) -> ArenaIndices:
        def ids(kind, names) -> np.ndarray:
            return np.array([[kind(f"{_prefix(e, envs)}{n}").id for n in names]
                             for e in range(envs)])

        joints = [[model.joint(f"{_prefix(e, envs)}{n}") for n in JOINTS] for e in range(envs)]
        geom_env = np.full(model.ngeom, -1)
        bodies = ids(model.body, (HULL_BODY, GOAL_BODY, *OBSTACLE_BODIES))
        for env in range(envs):
            geom_env[np.isin(model.geom_bodyid, bodies[env])] = env
        return cls(
            qpos=np.array([[int(j.qposadr[0]) for j in row] for row in joints]),
            dof=np.array([[int(j.dofadr[0]) for j in row] for row in joints]),
            actuators=ids(model.actuator, THRUSTERS),
            history=HISTORY_SIZE * np.arange(envs)[:, None] + np.arange(HISTORY_SIZE),
            obstacle_mocap=model.body_mocapid[ids(model.body, OBSTACLE_BODIES)],
            goal_mocap=model.body_mocapid[ids(model.body, (GOAL_BODY,))[:, 0]],
            offsets=grid_offsets(envs),
            geom_env=geom_env,
            hull_body=bodies[:, 0],
        )

    @property
    def envs(self) -> int:
        """Number of environments."""
        return len(self.qpos)

    def mocap_view(self, mocap_array: np.ndarray) -> np.ndarray:
        """``mocap_array`` (nmocap, k) of MjData as a view (E, 4, k): goal, then obstacles."""
        order = np.concatenate([self.goal_mocap[:, None], self.obstacle_mocap], axis=1)
        if not np.array_equal(order.ravel(), np.arange(order.size)):
            raise ValueError("the model's mocap bodies are not laid out goal, obstacles per "
                             "environment")
        return mocap_array.reshape(self.envs, 4, -1)

    def collision_radius(self, model: mujoco.MjModel) -> float:
        """The hull's collision radius (m), from the model."""
        return float(model.geom(f"{_prefix(0, self.envs)}{COLLISION_GEOM}").size[0])
