"""A recorded episode as one self-contained HTML file: a meshcat scene that plays on open.

The scene is drawn with meshcat's own client and exported with its own page writer, the one its
server uses to answer `meshcat.Visualizer.static_html`: the viewer (three.js) and every drawing
command are inlined as ``data:`` URLs, so the file loads nothing from the network and opens
from disk.

What it shows, seen from above (north up, orthographic-looking camera over the 20 m arena):
the arena water and its border, the goal rectangle (green), the obstacles (red) moving along
their full paths (drawn faint), the vessel (orange hull outline from the model) and the trail
of its path so far, coloured by the ensemble's sub-agent choice (CA, TA) when the recording
has choices. An overlay names the task, method, seed and outcome and shows the episode time.
An episode with wind shows an arrow of its mean wind (where the air goes, `WIND_ARROW_M_PER_M_S`
long per m/s) in the arena's south-east corner; one with waves replaces the flat water by a
`SURFACE_POINTS` x `SURFACE_POINTS` surface whose vertices follow the episode's own `WaveField`
at every frame, shaded from troughs (dark) to crests (light) since the camera looks from above.
meshcat's keyframes move whole objects only, so a small inline script moves the vertices from a
table of elevations (one row per frame, 16-bit) at the time meshcat's animation player shows.

All of it happens in this process, with no server, port or socket (meshcat's server would
listen for browsers on every interface while it runs). meshcat's client packs each command
(msgpack) and sends it over zmq to ``meshcat.servers.zmqserver``, whose
``ZMQWebSocketBridge.handle_zmq`` files it in a scene tree and writes the page from that tree
on ``get_scene``. `_SceneWindow` keeps both halves and replaces only the wire between them, so
the page is the one the server would write, byte for byte. It relies on meshcat 0.3.2's
internals (`_SceneWindow` names them); ``tests/test_render.py`` fails if they change.
"""

from __future__ import annotations

import base64
import html
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import meshcat
import meshcat.geometry as g
import meshcat.transformations as tf
import numpy as np
from meshcat.animation import Animation
from meshcat.servers.tree import SceneTree
from meshcat.servers.zmqserver import ZMQWebSocketBridge
from meshcat.visualizer import ViewerWindow

from usv_mujoco.io import atomic_write, check_target
from usv_mujoco.render.recording import Recording
from usv_mujoco.suite import constants

SEA = 0x0D2B45
"""Background: the water outside the arena."""
WATER = 0x2A6F97
"""The arena's water."""
GRID = 0x4A8DB7
"""Grid lines every `GRID_SPACING_M`."""
BORDER = 0xE8F1F8
"""The arena's edge."""
GOAL = 0x33CC4D
"""The goal rectangle."""
OBSTACLE = 0xCC2626
"""Obstacles (the MJCF's obstacle material)."""
OBSTACLE_PATH = 0xD98C99
"""Obstacles' full paths: a faint, thin red."""
HULL = 0xF27319
"""The vessel's hull (the MJCF's hull material)."""
TRAIL = 0xFFE14D
"""The vessel's trail when the recording has no sub-agent choices."""
CHOICE_COLOURS = (0x00E5FF, 0xFF3DD6)
"""Trail colour per sub-agent choice: CA cyan, TA magenta."""
COLLISION = 0xFFFFFF
"""Ring marking where a collision began."""
WIND = 0xB39DDB
"""The wind arrow."""
CREST = 0x8CC8E8
"""The sea surface at its highest elevation in the replay."""
TROUGH = 0x0F3550
"""The sea surface at its lowest (minus the highest) elevation."""

GRID_SPACING_M = 5.0
BORDER_WIDTH_M = 0.08
TRAIL_WIDTH_M = 0.12
OBSTACLE_PATH_WIDTH_M = 0.05
COLLISION_RING_RADIUS_M = 0.8
COLLISION_RING_WIDTH_M = 0.1
HULL_BASE_M = 0.04
"""Height of the hull's bottom face: above the trail (z 0.02), so the trail passes under it."""
HULL_HEIGHT_M = 0.15
OBSTACLE_HEIGHT_M = 0.3
CAMERA_FOV_DEG = 30.0
"""Narrow field of view from far above: nearly orthographic."""
VIEW_HALF_SIZE_M = constants.ARENA_HALF_SIZE_M + 2.0
"""Half the height of the view at the water (m): the arena and a 2 m margin for the captions."""
WIND_ARROW_M_PER_M_S = 0.5
"""Length of the wind arrow per m/s of mean wind speed (m per m/s)."""
WIND_ARROW_CENTRE_M = (constants.ARENA_HALF_SIZE_M - 3.0, 3.0 - constants.ARENA_HALF_SIZE_M)
"""Where the wind arrow's middle lies (east, north), m: the arena's south-east corner."""
WIND_ARROW_WIDTH_M = 0.25
WIND_ARROW_HEAD_M = 0.8
"""Length and width of the arrow's head (m), at most the arrow's length."""
WIND_ARROW_Z_M = 0.015
"""Height of the arrow: above the goal and the obstacles' paths, under the trail."""
SURFACE_POINTS = 24
"""Vertices along each side of the sea surface (over the arena, edge to edge)."""
SURFACE_TOP_M = -0.03
"""Where the surface's highest crest lies: under everything else the replay draws."""


def write_html(
    recording: Recording, path: str | os.PathLike[str], fps: float | None = None
) -> Path:
    """Write ``recording`` as a self-contained HTML replay at ``path``, atomically.

    ``fps``: animation frames per second (default: real time, 1 / control timestep). The
    target is checked before rendering, so a bad path fails fast with a clear error.
    """
    check_target(path)
    text = render_html(recording, fps)
    return atomic_write(path, lambda f: f.write(text.encode("utf-8")))


def render_html(recording: Recording, fps: float | None = None) -> str:
    """The HTML replay of ``recording`` as a string."""
    fps = 1.0 / recording.control_timestep_s if fps is None else float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps}")
    vis = meshcat.Visualizer(window=_SceneWindow())
    _draw_scene(vis, recording)
    vis.set_animation(_animation(vis, recording, fps), play=True, repetitions=1)
    script = "" if recording.waves is None else _surface_script(sea_surface(recording), fps)
    return _add_overlay(vis.static_html(), recording, fps, script)


class _Replies:
    """The server's side of the wire: keeps the answers ``handle_zmq`` sends."""

    def __init__(self) -> None:
        self.pending: list[bytes] = []

    def send(self, data: bytes) -> None:
        self.pending.append(bytes(data))


class _Wire:
    """The client's side of the wire: each request is handled by the bridge at once.

    Like zmq's REQ socket it alternates: one request, then its one reply.
    """

    def __init__(self, bridge: ZMQWebSocketBridge, replies: _Replies) -> None:
        self._bridge, self._replies = bridge, replies

    def send_multipart(self, frames: Sequence[bytes]) -> None:
        self._bridge.handle_zmq([bytes(frame) for frame in frames])

    def send(self, frame: bytes) -> None:
        self.send_multipart([frame])

    def recv(self) -> bytes:
        if len(self._replies.pending) != 1:
            raise RuntimeError(f"meshcat's scene tree gave {len(self._replies.pending)} replies "
                               "to one command")
        reply = self._replies.pending.pop()
        if reply.startswith(b"error"):  # the real client ignores these; here they are bugs
            raise RuntimeError(f"meshcat's scene tree refused a command: {reply.decode()}")
        return reply


class _SceneWindow(ViewerWindow):
    """A meshcat window whose commands go straight into meshcat's own scene tree, in-process.

    `ViewerWindow.send` and `ViewerWindow.get_scene` (meshcat's client: lowering, msgpack)
    talk to ``self.zmq_socket`` only; here it is a `_Wire` to a ``ZMQWebSocketBridge`` made
    without its ``__init__`` (which would bind the ports and start the server), given just
    what ``handle_zmq`` uses: the scene tree, an empty pool of browsers and a reply socket.
    `ViewerWindow.__init__`, which starts or connects to a server, is not called either.
    """

    def __init__(self) -> None:
        bridge = ZMQWebSocketBridge.__new__(ZMQWebSocketBridge)
        bridge.tree = SceneTree()
        bridge.websocket_pool = set()  # no browsers: nothing is forwarded
        bridge.zmq_socket = replies = _Replies()
        self.zmq_socket = _Wire(bridge, replies)


# -- scene -------------------------------------------------------------------------------------
def _basic(colour: int) -> g.MeshBasicMaterial:
    """Unlit, opaque material: the colour on screen is the colour given, from any angle."""
    return g.MeshBasicMaterial(color=colour)


def _place(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    return tf.translation_matrix([x, y, z]) @ tf.rotation_matrix(yaw, [0.0, 0.0, 1.0])


def _draw_scene(vis: meshcat.Visualizer, recording: Recording) -> None:
    _set_view(vis)
    _draw_arena(vis, flat_water=recording.waves is None)
    if recording.waves is not None:
        _draw_sea(vis, sea_surface(recording))
    if recording.wind_velocity is not None:
        _draw_wind(vis, recording.wind_velocity)
    if recording.goal_centre is not None:
        _draw_goal(vis, recording)
    _draw_obstacles(vis, recording)
    _draw_trail(vis, recording)
    _draw_collisions(vis, recording)
    _draw_usv(vis, recording)


def _set_view(vis: meshcat.Visualizer) -> None:
    """Camera far above the arena centre, north up; meshcat's grid and axes hidden."""
    camera = vis["/Cameras/default/rotated/<object>"]
    height = VIEW_HALF_SIZE_M / math.tan(math.radians(CAMERA_FOV_DEG / 2))
    # The camera's parent "rotated" turns y up into z up: (x, y, z) there is (x, -z, y) here.
    # A hair south of straight above fixes the orbit controls' heading: north up.
    camera.set_property("position", [0.0, height, 1e-3])
    camera.set_property("fov", CAMERA_FOV_DEG)
    camera.set_property("near", 0.5 * height)
    camera.set_property("far", 2.0 * height)
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    sea = [((SEA >> shift) & 0xFF) / 255.0 for shift in (16, 8, 0)]
    vis["/Background"].set_property("top_color", sea)
    vis["/Background"].set_property("bottom_color", sea)


def _draw_arena(vis: meshcat.Visualizer, flat_water: bool) -> None:
    half = constants.ARENA_HALF_SIZE_M
    if flat_water:
        vis["arena/water"].set_object(g.Box([2 * half, 2 * half, 0.02]), _basic(WATER))
        vis["arena/water"].set_transform(_place(0.0, 0.0, -0.03))
    ticks = np.arange(-half + GRID_SPACING_M, half, GRID_SPACING_M)
    ends = [((t, -half), (t, half)) for t in ticks] + [((-half, t), (half, t)) for t in ticks]
    points = np.array([[x, y, -0.01] for end in ends for x, y in end], dtype=np.float32)
    grid = g.LineSegments(g.PointsGeometry(points.T), g.LineBasicMaterial(color=GRID))
    vis["arena/grid"].set_object(grid)
    for i, (x, y, length, yaw) in enumerate(
        [(0, half, 2 * half, 0), (0, -half, 2 * half, 0),
         (half, 0, 2 * half, math.pi / 2), (-half, 0, 2 * half, math.pi / 2)]
    ):
        edge = vis[f"arena/border/{i}"]
        edge.set_object(g.Box([length + BORDER_WIDTH_M, BORDER_WIDTH_M, 0.01]), _basic(BORDER))
        edge.set_transform(_place(x, y, 0.0, yaw))


def _arrow(length: float) -> g.TriangularMeshGeometry:
    """A flat arrow along +x, ``length`` (m) long, centred on the origin."""
    head = min(WIND_ARROW_HEAD_M, length)
    tail, neck, tip, w = -length / 2, length / 2 - head, length / 2, WIND_ARROW_WIDTH_M / 2
    vertices = np.array([[tail, -w, 0], [neck, -w, 0], [neck, w, 0], [tail, w, 0],
                         [neck, -head / 2, 0], [tip, 0, 0], [neck, head / 2, 0]])
    return g.TriangularMeshGeometry(vertices, np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]]))


def _draw_wind(vis: meshcat.Visualizer, wind_velocity: np.ndarray) -> None:
    """The mean wind: an arrow pointing where the air goes, `WIND_ARROW_M_PER_M_S` per m/s."""
    east, north = (float(v) for v in wind_velocity)
    speed = math.hypot(east, north)
    if speed == 0.0:
        return
    vis["wind"].set_object(_arrow(WIND_ARROW_M_PER_M_S * speed), _basic(WIND))
    vis["wind"].set_transform(_place(*WIND_ARROW_CENTRE_M, WIND_ARROW_Z_M, math.atan2(north, east)))


class SeaSurface(NamedTuple):
    """The sea surface of a replay: a grid over the arena and its elevations at every frame."""

    xy: np.ndarray
    """Vertices (V, 2), m: `SURFACE_POINTS` squared, x fastest."""
    faces: np.ndarray
    """Triangles (F, 3) indexing `xy`."""
    elevation: np.ndarray
    """Wave elevation eta (n frames, V) at the vertices at the recording's times, m."""

    @property
    def peak(self) -> float:
        """Largest |eta| over the replay (m); 1 in a sea without waves, to scale by."""
        peak = float(np.abs(self.elevation).max(initial=0.0))
        return peak if peak > 0 else 1.0

    def heights(self, frame: int) -> np.ndarray:
        """Drawn heights (V,) of ``frame``: eta under `SURFACE_TOP_M` by the peak (m)."""
        return SURFACE_TOP_M - self.peak + self.elevation[frame]

    def colours(self, frame: int) -> np.ndarray:
        """Vertex colours (V, 3) of ``frame``: `TROUGH` at -peak to `CREST` at +peak."""
        share = 0.5 * (1.0 + self.elevation[frame] / self.peak)[:, None]
        return (1.0 - share) * _rgb(TROUGH) + share * _rgb(CREST)


def _rgb(colour: int) -> np.ndarray:
    return np.array([((colour >> shift) & 0xFF) / 255.0 for shift in (16, 8, 0)])


def sea_surface(recording: Recording) -> SeaSurface:
    """The replay's sea: ``recording.waves``' elevation on the grid at the recording's times."""
    half = constants.ARENA_HALF_SIZE_M
    ticks = np.linspace(-half, half, SURFACE_POINTS)
    x, y = (a.ravel() for a in np.meshgrid(ticks, ticks))
    corner = (SURFACE_POINTS * np.arange(SURFACE_POINTS - 1)[:, None]
              + np.arange(SURFACE_POINTS - 1)).ravel()[:, None]
    row = SURFACE_POINTS
    faces = np.concatenate([corner + [0, 1, row + 1], corner + [0, row + 1, row]])
    elevation = recording.waves.elevation(x[None], y[None], recording.t[:, None])
    return SeaSurface(np.stack([x, y], axis=1), faces, elevation)


def _draw_sea(vis: meshcat.Visualizer, surface: SeaSurface) -> None:
    vertices = np.c_[surface.xy, surface.heights(0)]
    mesh = g.TriangularMeshGeometry(vertices, surface.faces, color=surface.colours(0))
    vis["sea/surface"].set_object(mesh, g.MeshBasicMaterial(vertexColors=True))


def _draw_goal(vis: meshcat.Visualizer, recording: Recording) -> None:
    width, height = recording.goal_size
    x, y = recording.goal_centre
    vis["goal"].set_object(g.Box([width, height, 0.01]), _basic(GOAL))
    vis["goal"].set_transform(_place(x, y, 0.005))


def _draw_obstacles(vis: meshcat.Visualizer, recording: Recording) -> None:
    body = g.Cylinder(OBSTACLE_HEIGHT_M, recording.obstacle_radius)
    upright = _place(0.0, 0.0, OBSTACLE_HEIGHT_M / 2) @ tf.rotation_matrix(math.pi / 2, [1, 0, 0])
    for j in range(recording.obstacles_xy.shape[1]):
        vis[f"obstacles/{j}/body"].set_object(body, _basic(OBSTACLE))
        vis[f"obstacles/{j}/body"].set_transform(upright)
        path = _ribbon(recording.obstacles_xy[:, j], OBSTACLE_PATH_WIDTH_M, z=0.01)
        if path is not None:
            vis[f"obstacle_paths/{j}"].set_object(path, _basic(OBSTACLE_PATH))


def _ribbon(points: np.ndarray, width: float, z: float) -> g.TriangularMeshGeometry | None:
    """A flat band of ``width`` along the polyline ``points`` (None if it does not move)."""
    keep = np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6]
    points = points[keep]
    if len(points) < 2:
        return None
    tangent = np.gradient(points, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = 0.5 * width * np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return _band(points + side, points - side, z, closed=False)


def _band(left: np.ndarray, right: np.ndarray, z: float, closed: bool) -> g.TriangularMeshGeometry:
    """Flat triangle strip between the polylines ``left`` and ``right`` (p, 2) at height z."""
    p = len(left)
    vertices = np.empty((2 * p, 3))
    vertices[0::2, :2], vertices[1::2, :2], vertices[:, 2] = left, right, z
    i = 2 * np.arange(p if closed else p - 1)[:, None]
    faces = np.concatenate([i + [0, 1, 2], i + [1, 3, 2]]) % (2 * p)
    return g.TriangularMeshGeometry(vertices, faces)


def _hull_mesh(outline: np.ndarray, base: float, height: float) -> g.TriangularMeshGeometry:
    """The hull outline extruded from ``base`` up by ``height`` (m)."""
    m = len(outline)
    vertices = np.concatenate([np.c_[outline, np.full(m, base)],
                               np.c_[outline, np.full(m, base + height)]])
    fan = [[0, k, k + 1] for k in range(1, m - 1)]
    sides = [[k, (k + 1) % m, m + k] for k in range(m)]
    sides += [[(k + 1) % m, m + (k + 1) % m, m + k] for k in range(m)]
    faces = np.array(fan + [[m + a, m + c, m + b] for a, b, c in fan] + sides)
    return g.TriangularMeshGeometry(vertices, faces)


def _draw_usv(vis: meshcat.Visualizer, recording: Recording) -> None:
    hull = _hull_mesh(recording.hull_outline, HULL_BASE_M, HULL_HEIGHT_M)
    vis["usv"].set_object(hull, _basic(HULL))


def _trail_colour(recording: Recording, step: int) -> int:
    if recording.choices is None:
        return TRAIL
    return CHOICE_COLOURS[int(recording.choices[step]) % len(CHOICE_COLOURS)]


def _trail_segments(recording: Recording) -> list[int]:
    """Steps whose trail segment (frame k to k + 1) has a length worth drawing."""
    lengths = np.linalg.norm(np.diff(recording.usv_xy, axis=0), axis=1)
    return [k for k in range(recording.steps) if lengths[k] > 1e-6]


def _draw_trail(vis: meshcat.Visualizer, recording: Recording) -> None:
    xy = recording.usv_xy
    for k in _trail_segments(recording):
        (x0, y0), (x1, y1) = xy[k], xy[k + 1]
        length = math.hypot(x1 - x0, y1 - y0)
        segment = vis[f"trail/{k:05d}"]
        segment.set_object(
            g.Box([length + TRAIL_WIDTH_M / 2, TRAIL_WIDTH_M, 0.01]),
            _basic(_trail_colour(recording, k)),
        )
        segment.set_transform(
            _place(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.02, math.atan2(y1 - y0, x1 - x0))
        )


def collision_frames(recording: Recording) -> list[int]:
    """Frames where a collision begins: the recorded centre distance to an obstacle falls to
    the sum of the radii (the task's distance test)."""
    if recording.obstacles_xy.shape[1] == 0:
        return []
    offsets = recording.obstacles_xy - recording.usv_xy[:, None, :]
    touching = np.linalg.norm(offsets, axis=2).min(axis=1) <= (
        recording.hull_radius + recording.obstacle_radius
    )
    return [i for i in range(len(touching)) if touching[i] and (i == 0 or not touching[i - 1])]


def _ring(radius: float, width: float, z: float, segments: int = 48) -> g.TriangularMeshGeometry:
    angles = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    circle = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    outer, inner = (radius + width / 2) * circle, (radius - width / 2) * circle
    return _band(outer, inner, z, closed=True)


def _draw_collisions(vis: meshcat.Visualizer, recording: Recording) -> None:
    ring = _ring(COLLISION_RING_RADIUS_M, COLLISION_RING_WIDTH_M, z=0.03)
    for i in collision_frames(recording):
        x, y = recording.usv_xy[i]
        vis[f"collisions/{i:05d}"].set_object(ring, _basic(COLLISION))
        vis[f"collisions/{i:05d}"].set_transform(_place(x, y))


def _appear(animation: Animation, vis: meshcat.Visualizer, name: str, frame: int) -> None:
    """Hide ``name`` from the start of the animation until ``frame``."""
    animation.at_frame(vis, 0)[name].set_property("visible", "boolean", False)
    animation.at_frame(vis, frame)[name].set_property("visible", "boolean", True)


def _animation(vis: meshcat.Visualizer, recording: Recording, fps: float) -> Animation:
    """One keyframe per recorded frame: vessel pose, obstacle positions; trail and collision
    markers appear when they happen."""
    animation = Animation(default_framerate=fps)
    for i in range(len(recording.t)):
        with animation.at_frame(vis, i) as frame:
            x, y = recording.usv_xy[i]
            frame["usv"].set_transform(_place(x, y, 0.0, recording.usv_yaw[i]))
            for j, (ox, oy) in enumerate(recording.obstacles_xy[i]):
                frame[f"obstacles/{j}"].set_property("position", "vector3", [ox, oy, 0.0])
    for k in _trail_segments(recording):
        _appear(animation, vis, f"trail/{k:05d}", k + 1)
    for i in collision_frames(recording):
        _appear(animation, vis, f"collisions/{i:05d}", i)
    return animation


# -- overlay -----------------------------------------------------------------------------------
def _hex(colour: int) -> str:
    return f"#{colour:06x}"


def _outcome(recording: Recording) -> tuple[str, str]:
    """Headline (SUCCESS / FAILURE) and details of the episode's flags."""
    flags = recording.flags
    if recording.goal_centre is not None:
        reached = flags.get("goal_reached")
        details = [f"goal reached at {flags.get('time_to_goal_s', math.nan):.1f} s"
                   if reached else "goal not reached"]
    else:
        details = ["passed the obstacles" if flags.get("obstacles_passed")
                   else "obstacles not passed"]
    if collision_frames(recording) or (flags.get("collided") and not flags.get("left_arena")):
        details.append("collided")
    if flags.get("left_arena"):
        details.append("left the arena")
    return ("SUCCESS" if flags.get("success") else "FAILURE"), ", ".join(details)


def _legend(recording: Recording) -> list[tuple[int, str]]:
    """(colour, name) of what the replay shows."""
    entries = [(HULL, "USV")]
    if recording.wind_velocity is not None and np.any(recording.wind_velocity != 0):
        speed = float(np.hypot(*recording.wind_velocity))
        entries.append((WIND, f"mean wind {speed:.1f} m/s (arrow: {WIND_ARROW_M_PER_M_S:g} m "
                              "per m/s)"))
    if recording.waves is not None:
        entries += [(CREST, "wave crest"), (TROUGH, "wave trough")]
    if recording.obstacles_xy.shape[1]:
        entries += [(OBSTACLE, "obstacle"), (OBSTACLE_PATH, "obstacle path")]
    if recording.goal_centre is not None:
        entries.append((GOAL, "goal"))
    if collision_frames(recording):
        entries.append((COLLISION, "collision"))
    if recording.choices is None:
        return [*entries, (TRAIL, "USV path")]
    return entries + [
        (CHOICE_COLOURS[k % len(CHOICE_COLOURS)], f"path: {name} chosen")
        for k, name in enumerate(recording.choice_names)
    ]


SURFACE_LEVELS = 32767
"""The table of elevations holds each as a 16-bit multiple of peak / `SURFACE_LEVELS`."""


def _surface_table(surface: SeaSurface) -> np.ndarray:
    """The elevations as the page holds them: int16 (n, V), eta = value * peak / levels."""
    return np.round(surface.elevation / surface.peak * SURFACE_LEVELS).astype("<i2")


def _surface_script(surface: SeaSurface, fps: float) -> str:
    """The script that moves the surface's vertices and colours to the frame the animation
    shows, interpolating between frames as meshcat's keyframes do (linearly)."""
    table = base64.b64encode(_surface_table(surface).tobytes()).decode("ascii")
    trough, crest = _rgb(TROUGH).tolist(), _rgb(CREST).tolist()
    return f"""
<script id="usv-replay-sea" data-levels="{SURFACE_LEVELS}" data-peak="{surface.peak!r}">
(function () {{
  var bytes = atob("{table}"), raw = new Uint8Array(bytes.length);
  for (var b = 0; b < bytes.length; b++) raw[b] = bytes.charCodeAt(b);
  var eta = new Int16Array(raw.buffer), frames = {len(surface.elevation)};
  var count = {len(surface.xy)}, unit = {surface.peak / SURFACE_LEVELS!r};
  var datum = {SURFACE_TOP_M - surface.peak!r}, fps = {fps!r}, shown = -1;
  var trough = {trough}, crest = {crest};
  function update() {{
    var mesh = viewer.scene_tree.find(["meshcat", "sea", "surface", "<object>"]).object;
    if (mesh.geometry !== undefined) {{
      var f = Math.min(Math.max(viewer.animator.time * fps, 0), frames - 1);
      if (f !== shown) {{
        var i = Math.floor(f), j = Math.min(i + 1, frames - 1), s = f - i;
        var pos = mesh.geometry.attributes.position, col = mesh.geometry.attributes.color;
        for (var v = 0; v < count; v++) {{
          var z = ((1 - s) * eta[i * count + v] + s * eta[j * count + v]) * unit;
          pos.array[3 * v + 2] = datum + z;
          var share = 0.5 * (1 + z / (unit * {SURFACE_LEVELS}));
          for (var c = 0; c < 3; c++)
            col.array[3 * v + c] = (1 - share) * trough[c] + share * crest[c];
        }}
        pos.needsUpdate = true;
        col.needsUpdate = true;
        shown = f;
        viewer.set_dirty();
      }}
    }}
    requestAnimationFrame(update);
  }}
  requestAnimationFrame(update);
}})();
</script>
"""


def _add_overlay(page: str, recording: Recording, fps: float, script: str = "") -> str:
    """Insert a title bar (task, method, seed, outcome, clock), a legend bar and ``script``."""
    headline, details = _outcome(recording)
    colour = "#7ee787" if headline == "SUCCESS" else "#ff7b72"
    swatches = "".join(
        f'<span style="margin-right:14px"><span style="display:inline-block;width:11px;'
        f'height:11px;margin-right:5px;vertical-align:-1px;background:{_hex(c)}"></span>'
        f"{html.escape(name)}</span>"
        for c, name in _legend(recording)
    )
    method = html.escape(recording.method or "unknown method")
    duration = float(recording.t[-1] - recording.t[0])
    bar = "position:absolute;left:12px;z-index:10;color:#fff;font:13px/1.4 sans-serif;"
    bar += "pointer-events:none;text-shadow:0 0 3px #000"
    overlay = f"""
<div id="usv-replay-title" style="{bar};top:6px">
  <b style="font-size:15px">{html.escape(recording.task)}</b> &middot; {method} &middot;
  seed {int(recording.seed)}<br>
  <b style="color:{colour}">{headline}</b> &middot; {html.escape(details)} &middot;
  <span id="usv-replay-clock">t = 0.0 s of {duration:.1f} s</span>
</div>
<div id="usv-replay-legend" style="{bar};bottom:8px">{swatches}</div>
<script>
(function () {{
  var clock = document.getElementById("usv-replay-clock");
  var scale = {fps * recording.control_timestep_s!r}, total = {duration!r};
  function tick() {{  // once per frame, after the viewer has advanced the animation
    var t = Math.min(viewer.animator.time * scale, total);
    clock.textContent = "t = " + t.toFixed(1) + " s of " + total.toFixed(1) + " s";
    requestAnimationFrame(tick);
  }}
  requestAnimationFrame(tick);
}})();
</script>
{script}"""
    head, body_end, tail = page.rpartition("</body>")
    if not body_end:
        raise RuntimeError("meshcat's static HTML has no </body>; cannot add the overlay")
    return head + overlay + body_end + tail
