"""What the scene's kernels take: named records and arrays, and a sub-batch's held as one object.

`SceneRecords`, `SceneArrays` and `EpisodeDraws` are NamedTuples, which numba types field by
field. A kernel called from Python unboxes every array it is handed, on every call:
`usv_mujoco.suite.core.control_step`'s records, physics and arrays are 38 arrays, though they
are the same objects from step to step. `hold` puts the three in one numba structref
(`HeldArguments`), made again only when the physics' arguments are replaced
(`SceneCore._held_arguments`); a kernel that takes it unboxes one pointer.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, types
from numba.core.extending import overload
from numba.experimental import structref

from usv_mujoco.world.traffic import CrowdArrays


class SceneRecords(NamedTuple):
    """The scene's constant records for the kernels, each a (1,) array."""

    scene: np.ndarray
    """The `SCENE` record."""
    pilot: np.ndarray
    """The autopilot's `PILOT` record."""
    traffic: np.ndarray
    """The obstacle traffic's `TRAFFIC` record."""
    tracker: np.ndarray
    """The sensor's `TRACKER` record."""


class SceneArrays(NamedTuple):
    """The arrays of E environments the kernels read and write (slices of `SceneCore`'s)."""

    env: np.ndarray
    """Each environment's `ENV` record (E,)."""
    observations: np.ndarray
    """Each environment's `OBSERVATION` (E,)."""
    tracks: np.ndarray
    """The obstacles' tracks (E, n, 2) (`usv_mujoco.world.sensing.TRACK`)."""
    noise: np.ndarray
    """This step's sensor noise (E, n, 2) (m)."""
    crowds: CrowdArrays
    """The obstacle traffic (E crowds)."""


class EpisodeDraws(NamedTuple):
    """New episodes' scenes, drawn for k environments (`SceneCore.reset`)."""

    envs: np.ndarray
    """The environments (k,) (indices into the `SceneArrays` the kernel takes)."""
    x: np.ndarray
    """The vessels' start x (k,) (m)."""
    y: np.ndarray
    """Their start y (k,) (m)."""
    goals: np.ndarray
    """The goal centres (k, 2) (m)."""
    starts: np.ndarray
    """The obstacles' starts (k, n, 2) (m)."""
    ends: np.ndarray
    """Their destinations (k, n, 2) (m)."""
    routes: np.ndarray
    """Their A* routes, as cell pairs (k, n) of the traffic's `RouteTable` (zeros in a scene
    without obstacles)."""
    waters: np.ndarray
    """The currents (k, 2) (east, north) (m/s)."""
    seen: np.ndarray
    """The obstacles' first sensed positions (k, n, 2) (m)."""


@structref.register
class HeldType(types.StructRef):
    """numba's type of a `HeldArguments`: its three fields' types."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(kind)) for name, kind in fields)


class HeldArguments(structref.StructRefProxy):
    """A sub-batch's `SceneRecords`, `KernelPhysics` and `SceneArrays` in one compiled object
    (``records``, ``physics`` and ``arrays`` in compiled code), made by `hold`."""


structref.define_boxing(HeldType, HeldArguments)


def _new_held(records, physics, arrays):
    """A `HeldArguments` of the three, for compiled code (`hold`)."""
    raise TypeError("_new_held is called from compiled code only")


@overload(_new_held)
def _new_held_typed(records, physics, arrays):
    kind = HeldType([("records", records), ("physics", physics), ("arrays", arrays)])

    def new(records, physics, arrays):
        held = structref.new(kind)
        held.records, held.physics, held.arrays = records, physics, arrays
        return held
    return new


@njit(cache=True)
def hold(records: SceneRecords, physics, arrays: SceneArrays) -> HeldArguments:
    """``records``, ``physics`` (`KernelPhysics`) and ``arrays`` held in one `HeldArguments`,
    which keeps them alive (references, not copies: writes through either land in both)."""
    return _new_held(records, physics, arrays)
