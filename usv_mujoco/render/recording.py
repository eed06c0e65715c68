"""Recording one episode as plain arrays: what a replay needs, readable without the simulator.

A `Recording` holds the vessel's pose, the obstacles' positions and the time at the reset and
after every control step, the static scene (goal rectangle, hull outline, radii, read from the
compiled MuJoCo model rather than repeated here), the sub-agent choices when the caller gives
them (the ensemble's), the episode's success flags, and its weather when it had any (the mean
wind and the component waves of the realization the environment drew, read through
`usv_mujoco.suite.task.USVTask.weather`). `EpisodeRecorder` collects the frames
from a suite environment's physics as the caller steps it: rendering only reads the physics,
never writes it, and never runs a policy. Recordings save to and load from ``.npz`` so replays
can be re-rendered later.
"""

from __future__ import annotations

import dataclasses
import json
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from usv_mujoco.io import atomic_write, is_number, json_field
from usv_mujoco.suite.physics import GOAL_BODY, OBSTACLE_BODIES
from usv_mujoco.vessel.model import COLLISION_GEOM, HULL_MESH
from usv_mujoco.vessel.waves import WaveField

FORMAT = "usv-mujoco-recording"
"""Tag stored in every recording file, so other ``.npz`` files are refused."""
VERSION = 1
"""Version of the file layout."""
_WAVE_FIELDS = ("omega", "amplitude", "direction", "phase")
"""The `WaveField` arrays, the rows of a recording file's ``wave_components`` (4, N)."""

_ARRAYS = ("t", "usv_xy", "usv_yaw", "obstacles_xy", "goal_size", "hull_outline")
_META_KEYS = ("task", "method", "seed", "control_timestep_s", "goal_centre", "hull_radius",
              "obstacle_radius", "choice_names", "flags")


@dataclasses.dataclass(frozen=True, eq=False)
class Recording:
    """One episode: n frames (the reset, then one per control step) and the static scene."""

    task: str
    """Suite task name, e.g. ``"path_planning"``."""
    method: str
    """Method that drove the vessel (free text, e.g. ``"ensemble"``)."""
    seed: int
    """Scene seed the episode was played with."""
    control_timestep_s: float
    """Time between two frames (s)."""
    t: np.ndarray
    """Time of each frame (n,), s."""
    usv_xy: np.ndarray
    """Vessel position (n, 2), m."""
    usv_yaw: np.ndarray
    """Vessel heading (n,), rad counter-clockwise from east."""
    obstacles_xy: np.ndarray
    """True obstacle positions (n, k, 2), m; k = 0 in scenes without obstacles."""
    goal_centre: np.ndarray | None
    """Centre (2,) of the goal rectangle, m; None in scenes without a goal."""
    goal_size: np.ndarray
    """Goal rectangle (width along x, height along y), m."""
    hull_outline: np.ndarray
    """Hull outline (m, 2) in the body frame (x forward, y to port), counter-clockwise, m."""
    hull_radius: float
    """Radius of the hull's collision cylinder, m."""
    obstacle_radius: float
    """Radius of each obstacle, m."""
    choices: np.ndarray | None = None
    """Sub-agent chosen for each step (n - 1,) as an index into `choice_names`, or None."""
    choice_names: tuple[str, ...] = ()
    """Names of the sub-agents the choices index, e.g. ``("CA", "TA")``."""
    flags: dict[str, Any] = dataclasses.field(default_factory=dict)
    """The episode's success flags and path statistics (`EpisodeFlags` fields and ``success``)."""
    wind_velocity: np.ndarray | None = None
    """Mean wind over ground (east, north) (2,), m/s, or None in calm air."""
    waves: WaveField | None = None
    """The episode's sea, its clock at 0 at the reset (the frames' `t`), or None in calm water."""

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        for name in _ARRAYS:
            put(name, np.asarray(getattr(self, name), dtype=np.float64))
        if self.goal_centre is not None:
            put("goal_centre", np.asarray(self.goal_centre, dtype=np.float64))
        if self.choices is not None:
            put("choices", np.asarray(self.choices, dtype=np.int64))
        put("choice_names", tuple(str(name) for name in self.choice_names))
        put("flags", dict(self.flags))
        if self.wind_velocity is not None:
            put("wind_velocity", np.asarray(self.wind_velocity, dtype=np.float64))
        if self.waves is not None and not isinstance(self.waves, WaveField):
            raise ValueError(f"waves must be a WaveField or None, got {self.waves!r}")
        self._validate()

    def _validate(self) -> None:
        if self.t.ndim != 1 or len(self.t) < 1:
            raise ValueError(f"t must have shape (n,) with n >= 1 frames, got {self.t.shape}")
        n = len(self.t)
        expected = {"usv_xy": (n, 2), "usv_yaw": (n,), "goal_size": (2,)}
        for name, shape in expected.items():
            _check_shape(name, getattr(self, name), shape)
        obstacles = self.obstacles_xy
        if obstacles.ndim != 3 or obstacles.shape[0] != n or obstacles.shape[2] != 2:
            raise ValueError(f"obstacles_xy must have shape ({n}, k, 2), got {obstacles.shape}")
        if self.hull_outline.ndim != 2 or self.hull_outline.shape[1] != 2:
            raise ValueError(f"hull_outline must have shape (m, 2), got {self.hull_outline.shape}")
        if len(self.hull_outline) < 3:
            raise ValueError(f"hull_outline needs >= 3 points, got {len(self.hull_outline)}")
        if self.goal_centre is not None:
            _check_shape("goal_centre", self.goal_centre, (2,))
        if self.wind_velocity is not None:
            _check_shape("wind_velocity", self.wind_velocity, (2,))
            if not np.isfinite(self.wind_velocity).all():
                raise ValueError(f"wind_velocity must be finite (m/s), got {self.wind_velocity}")
        if not self.control_timestep_s > 0:
            raise ValueError(f"control_timestep_s must be > 0, got {self.control_timestep_s}")
        if self.choices is not None:
            _check_shape("choices", self.choices, (n - 1,))
            if self.choices.size and not (
                0 <= self.choices.min() and self.choices.max() < len(self.choice_names)
            ):
                raise ValueError(
                    f"choices must index choice_names {self.choice_names}, "
                    f"got values in [{self.choices.min()}, {self.choices.max()}]"
                )

    @property
    def steps(self) -> int:
        """Number of control steps (frames after the reset)."""
        return len(self.t) - 1

    def save_npz(self, path: str | os.PathLike[str]) -> Path:
        """Write the recording to ``path`` (``.npz``) atomically; returns the path."""
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        if self.choices is not None:
            arrays["choices"] = self.choices
        if self.wind_velocity is not None:
            arrays["wind_velocity"] = self.wind_velocity
        if self.waves is not None:
            arrays["wave_components"] = np.stack([getattr(self.waves, f) for f in _WAVE_FIELDS])
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "task": self.task,
            "method": self.method,
            "seed": int(self.seed),
            "control_timestep_s": float(self.control_timestep_s),
            "goal_centre": None if self.goal_centre is None else self.goal_centre.tolist(),
            "hull_radius": float(self.hull_radius),
            "obstacle_radius": float(self.obstacle_radius),
            "choice_names": list(self.choice_names),
            "flags": self.flags,
        }
        arrays["meta"] = np.array(json.dumps(meta))
        return atomic_write(path, lambda f: np.savez_compressed(f, **arrays))

    @classmethod
    def load_npz(cls, path: str | os.PathLike[str]) -> Recording:
        """Read a recording written by `save_npz`; ValueError for any other file."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no recording at {path}")
        try:
            data = np.load(path, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ValueError("a single array, not an archive")
            with data:
                contents = {name: data[name] for name in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
            raise ValueError(f"{path} is not a usv-mujoco recording (.npz): {err}") from err
        if "meta" not in contents:
            raise ValueError(f"{path} is not a usv-mujoco recording: no 'meta' entry")
        try:
            meta = json.loads(str(contents["meta"]))
        except (json.JSONDecodeError, RecursionError) as err:
            reason = "it nests too deeply" if isinstance(err, RecursionError) else err
            raise ValueError(f"{path} is not a usv-mujoco recording: bad 'meta': {reason}") \
                from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError(f"{path} is not a usv-mujoco recording: format tag missing")
        if meta.get("version") != VERSION:
            raise ValueError(
                f"{path}: recording version {meta.get('version')} is not supported "
                f"(this code reads version {VERSION})"
            )
        missing = [name for name in _ARRAYS if name not in contents]
        missing += [key for key in _META_KEYS if key not in meta]
        if missing:
            raise ValueError(f"{path} is not a complete recording: missing {missing}")
        for key, (accepted, meaning) in _META_FIELDS.items():
            json_field(f"{path}: recording meta", meta, key, accepted, meaning)
        goal = meta["goal_centre"]
        waves = contents.get("wave_components")
        if waves is not None:
            if waves.ndim != 2 or waves.shape[0] != len(_WAVE_FIELDS):
                raise ValueError(f"{path}: wave_components must have shape (4, N), got "
                                 f"{waves.shape}")
            waves = WaveField(*waves)
        return cls(
            task=meta["task"],
            method=meta["method"],
            seed=meta["seed"],
            control_timestep_s=meta["control_timestep_s"],
            goal_centre=None if goal is None else np.asarray(goal),
            hull_radius=meta["hull_radius"],
            obstacle_radius=meta["obstacle_radius"],
            choices=contents.get("choices"),
            choice_names=tuple(meta["choice_names"]),
            flags=meta["flags"],
            wind_velocity=contents.get("wind_velocity"),
            waves=waves,
            **{name: contents[name] for name in _ARRAYS},
        )


def _is_text_list(value: Any) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


_META_FIELDS: dict[str, tuple[Any, str]] = {
    "task": (lambda v: isinstance(v, str), "a string"),
    "method": (lambda v: isinstance(v, str), "a string"),
    "seed": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    "control_timestep_s": (lambda v: is_number(v) and v > 0, "a number of seconds > 0"),
    "goal_centre": (lambda v: v is None or isinstance(v, list) and len(v) == 2
                    and all(map(is_number, v)), "null or a pair of numbers (m)"),
    "hull_radius": (lambda v: is_number(v) and v > 0, "a number of metres > 0"),
    "obstacle_radius": (lambda v: is_number(v) and v >= 0, "a number of metres >= 0"),
    "choice_names": (_is_text_list, "a list of strings"),
    "flags": (lambda v: isinstance(v, dict), "a JSON object"),
}
"""Each meta field's check and what it must be."""


def _check_shape(name: str, array: np.ndarray, shape: tuple[int, ...]) -> None:
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (h, 2) of planar ``points``, counter-clockwise (Andrew's monotone chain)."""
    unique = sorted({(float(x), float(y)) for x, y in np.asarray(points)[:, :2]})
    if len(unique) < 3:
        return np.array(unique)

    def half(sequence: list[tuple[float, float]]) -> list[tuple[float, float]]:
        chain: list[tuple[float, float]] = []
        for p in sequence:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        return chain[:-1]

    return np.array(half(unique) + half(unique[::-1]))


def _cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def hull_outline(model: mujoco.MjModel) -> np.ndarray:
    """The visual hull mesh projected on the water plane: body-frame convex polygon (m, 2).

    MuJoCo stores mesh vertices in the mesh's inertial frame; the geom's pose maps them back
    to the body frame.
    """
    mesh = model.mesh(HULL_MESH)
    start, count = int(mesh.vertadr[0]), int(mesh.vertnum[0])
    vertices = model.mesh_vert[start:start + count].astype(np.float64)
    geom = next(g for g in range(model.ngeom) if model.geom_dataid[g] == mesh.id
                and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH)
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
    body = vertices @ rotation.reshape(3, 3).T + model.geom_pos[geom]
    return convex_hull(body[:, :2])


def _first_geom(model: mujoco.MjModel, body: str) -> int:
    return int(model.body_geomadr[model.body(body).id])


def scene_geometry(model: mujoco.MjModel) -> dict[str, Any]:
    """Static geometry of the arena read from the compiled model (m)."""
    return {
        "goal_size": 2.0 * model.geom_size[_first_geom(model, GOAL_BODY), :2],
        "hull_outline": hull_outline(model),
        "hull_radius": float(model.geom(COLLISION_GEOM).size[0]),
        "obstacle_radius": float(model.geom_size[_first_geom(model, OBSTACLE_BODIES[0]), 0]),
    }


class EpisodeRecorder:
    """Collects one episode's frames from a suite environment; call it after every timestep.

    Usage: ``recorder = EpisodeRecorder(env)``, then ``recorder(env)`` after the reset and after
    every step, and finally ``recorder.recording(...)``.
    """

    def __init__(self, env: Any) -> None:
        self._has_obstacles = bool(env.task.has_obstacles)
        self._frames: list[tuple[float, np.ndarray, float, np.ndarray]] = []
        self._weather = None

    def __call__(self, env: Any, timestep: Any = None) -> None:
        if not self._frames:  # the reset: the episode's weather, which its steps blow with
            self._weather = env.task.weather
        physics = env.physics
        obstacles = physics.obstacle_positions() if self._has_obstacles else np.zeros((0, 2))
        self._frames.append(
            (physics.time(), physics.usv_position(), physics.usv_heading(), obstacles)
        )

    def recording(
        self,
        env: Any,
        *,
        seed: int,
        flags: dict[str, Any],
        method: str = "",
        task: str | None = None,
        choices: Any = None,
        choice_names: tuple[str, ...] = (),
    ) -> Recording:
        """The recorded episode; ``choices`` (one per step) index ``choice_names``."""
        frames = self._frames
        if choices is not None and len(choices) != len(frames) - 1:
            raise ValueError(
                f"{len(choices)} choices for {len(frames) - 1} steps; expected one per step"
            )
        t, usv_xy, usv_yaw, obstacles_xy = (np.array(c) for c in zip(*frames, strict=True))
        physics, weather = env.physics, self._weather
        return Recording(
            task=task or env.task.scene,
            method=method,
            seed=int(seed),
            control_timestep_s=float(env.control_timestep()),
            t=t,
            usv_xy=usv_xy,
            usv_yaw=usv_yaw,
            obstacles_xy=obstacles_xy.reshape(len(frames), -1, 2),
            goal_centre=physics.goal_position() if env.task.has_goal else None,
            choices=None if choices is None else np.asarray(choices),
            choice_names=tuple(choice_names) if choices is not None else (),
            flags=flags,
            wind_velocity=None if weather.wind is None else weather.wind.mean_velocity,
            waves=weather.waves,
            **scene_geometry(physics.model.ptr),
        )
