"""The vessel's MJCF: locating the assets and compiling a model for given `VesselParams`.

The MJCF holds geometry and the rigid-body inertia of the default ("paper") hull. Building a
model for other parameters edits the spec before compiling (hull mass, CG offset and yaw
inertia, collision radius, hull scale, thruster positions, their lagged-state range and lag),
so the compiled model is always consistent with the parameters and the rest of the code reads
rigid-body facts from it. The thruster actuators hold each thruster's lagged state (propeller
speed or thrust) as their activation and apply no force themselves: the coupling applies the
thrust (`usv_mujoco.vessel.thrusters`).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
from pathlib import Path

import mujoco
import numpy as np

from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.thrusters import ThrusterLaw

HULL_BODY = "usv"
"""Name of the hull body."""
JOINTS = ("usv_x", "usv_y", "usv_yaw")
"""Planar joints: east slide (m), north slide (m), yaw hinge (rad, counter-clockwise)."""
THRUSTERS = ("thruster_port", "thruster_starboard")
"""Actuator (and site) names of the two stern thrusters, port first."""
COLLISION_GEOM = "usv_collision"
"""The hull's collision sphere at the waterline; its radius is `VesselParams.hull_radius`."""
HULL_MESH = "usv_hull"
"""Visual hull mesh, drawn for a 0.5 m hull radius and scaled for others."""

HISTORY_SIZE = 4
"""``userdata`` entries per vessel: whether the last substep was the coupling's (1) or the state
was set since (0), and the body velocity (u, v, r) at its start."""

_DESIGN_HULL_RADIUS_M = 0.5
_THRUSTER_SETBACK = 0.9
"""Thruster x position as a fraction of the hull radius behind the body origin."""


def assets_dir() -> Path:
    """Directory of the MJCF files and shipped policies (works for installed and source trees)."""
    source = Path(__file__).resolve().parents[2] / "assets"
    if (source / "scene.xml").is_file():
        return source
    installed = Path(str(importlib.resources.files("usv_mujoco") / "assets"))
    if (installed / "scene.xml").is_file():
        return installed
    raise FileNotFoundError(f"usv-mujoco assets not found in {source} or {installed}")


def asset_path(name: str) -> Path:
    """Path of an asset file such as ``"scene.xml"``; raises listing the available MJCF files."""
    path = assets_dir() / name
    if not path.is_file():
        available = sorted(p.name for p in assets_dir().glob("*.xml"))
        raise FileNotFoundError(f"no asset {name!r}; available MJCF files: {available}")
    return path


def build_spec(params: VesselParams, scene: str = "scene.xml") -> mujoco.MjSpec:
    """The MJCF spec of ``scene`` with the vessel set up for ``params``."""
    spec = mujoco.MjSpec.from_file(str(asset_path(scene)))
    body = spec.body(HULL_BODY)
    body.mass = params.mass
    body.ipos = [params.cg_x, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.inertia = [params.yaw_inertia / 2.0, params.yaw_inertia / 2.0, params.yaw_inertia]
    body.explicitinertial = True
    radius = params.hull_radius
    spec.geom(COLLISION_GEOM).size = [radius, 0.0, 0.0]
    scale = radius / _DESIGN_HULL_RADIUS_M
    spec.mesh(HULL_MESH).scale = [scale, scale, 1.0]
    law = ThrusterLaw.of(params)
    for name, side in zip(THRUSTERS, (1.0, -1.0), strict=True):
        spec.site(name).pos = [-_THRUSTER_SETBACK * radius, side * params.thruster_lever_arm, 0.0]
        actuator = spec.actuator(name)
        actuator.ctrlrange = list(law.state_range)
        actuator.dynprm[0] = law.time_constant_s
    return spec


def build_model(
    params: VesselParams, scene: str = "scene.xml", physics_timestep: float | None = None
) -> mujoco.MjModel:
    """A compiled model of ``scene`` for ``params``, optionally with another physics timestep."""
    spec = build_spec(params, scene)
    if physics_timestep is not None:
        spec.option.timestep = physics_timestep
    return spec.compile()


@dataclasses.dataclass(frozen=True)
class VesselIndices:
    """Addresses of the vessel's joints, actuators and body in a compiled model."""

    body: int
    qpos: np.ndarray
    """qpos addresses of (x, y, yaw)."""
    dof: np.ndarray
    """dof (qvel) addresses of (x, y, yaw)."""
    actuators: np.ndarray
    """Actuator ids of (port, starboard)."""
    history: slice
    """``userdata`` entries of the coupling's history: (valid, u, v, r) of the last substep."""

    @classmethod
    def of(cls, model: mujoco.MjModel) -> VesselIndices:
        joints = [model.joint(name) for name in JOINTS]
        if model.nuserdata < HISTORY_SIZE:
            raise ValueError(f"the vessel's model needs nuserdata >= {HISTORY_SIZE} for the "
                             f"coupling's history, got {model.nuserdata}")
        return cls(
            body=model.body(HULL_BODY).id,
            qpos=np.array([int(j.qposadr[0]) for j in joints]),
            dof=np.array([int(j.dofadr[0]) for j in joints]),
            actuators=np.array([model.actuator(name).id for name in THRUSTERS]),
            history=slice(0, HISTORY_SIZE),
        )
