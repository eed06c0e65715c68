"""Replays: recording episodes, npz round trips, self-contained HTML, atomic and safe writes,
and no socket or process while a replay is written."""

from __future__ import annotations

import base64
import html.parser
import json
import multiprocessing
import os
import re
import socket
import subprocess
import sys
import threading

import meshcat
import numpy as np
import pytest
import umsgpack
import zmq

from usv_mujoco import suite
from usv_mujoco.experiments.methods.registry import load_policy
from usv_mujoco.experiments.runs.replays import record_episode, replay_to_html
from usv_mujoco.render import EpisodeRecorder, Recording, html_from_npz, meshcat_html, write_html
from usv_mujoco.suite import constants
from usv_mujoco.vessel.waves import SeaState


def _env(task: str = "path_planning"):
    return suite.load("usv", task, task_kwargs={"random": 0, "terminate_on_collision": False})


class StubEnsemble:
    """Chooses a sub-agent per step like the ensemble: blocks of 10 CA, then 10 TA (each slot
    counting its own episode's steps)."""

    def __init__(self) -> None:
        self.steps: dict[int, int] = {}

    def start_slots(self, slots) -> None:
        self.steps.update(dict.fromkeys(slots.tolist(), 0))

    def choose_batch(self, observations, slots) -> tuple[np.ndarray, np.ndarray]:
        picks = []
        for slot in slots.tolist():
            self.steps[slot] += 1
            picks.append(((self.steps[slot] - 1) // 10) % 2)
        return np.full(len(slots), 2), np.array(picks)  # north, and the sub-agent


def synthetic(steps: int = 300, choices: bool = True) -> Recording:
    """An episode of ``steps`` (300: the 60 s limit) weaving up the arena, not simulated."""
    t = 0.2 * np.arange(steps + 1)
    usv = np.stack([6 * np.sin(t / 5), -8 + 16 * t / t[-1]], axis=1)
    obstacle_xy = np.stack(
        [np.stack([np.full_like(t, 4.0 * j - 4), 6 - 12 * t / t[-1]], axis=1) for j in range(3)],
        axis=1,
    )
    return Recording(
        task="path_planning", method="synthetic", seed=7, control_timestep_s=0.2, t=t,
        usv_xy=usv, usv_yaw=np.unwrap(np.arctan2(np.gradient(usv[:, 1]), np.gradient(usv[:, 0]))),
        obstacles_xy=obstacle_xy, goal_centre=np.array([1.0, 8.0]), goal_size=np.array([5.0, 1.0]),
        hull_outline=np.array([[-0.5, -0.25], [0.2, -0.25], [0.5, 0.0], [0.2, 0.25], [-0.5, 0.25]]),
        hull_radius=0.5, obstacle_radius=0.5,
        choices=(np.arange(steps) // 20) % 2 if choices else None,
        choice_names=("CA", "TA") if choices else (),
        flags={"success": True, "goal_reached": True, "collided": False, "time_to_goal_s": 60.0},
    )


@pytest.fixture(scope="module")
def random_recording() -> Recording:
    return record_episode(_env(), load_policy("random", seed=1), seed=3, method="random")


@pytest.fixture(scope="module")
def random_html(random_recording, tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("replay") / "random.html"
    write_html(random_recording, path)
    return path.read_text(encoding="utf-8")


def commands(page: str) -> list[dict]:
    """The drawing commands meshcat embeds in a static page (msgpack in data: URLs)."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', page)
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def clips(page: str) -> dict[str, dict]:
    """Animation clip of each animated path, from the page's one set_animation command."""
    (animation,) = [c for c in commands(page) if c["type"] == "set_animation"]
    assert animation["options"]["play"] is True
    return {a["path"]: a["clip"] for a in animation["animations"]}


@pytest.fixture
def no_sockets_or_processes(monkeypatch) -> list[str]:
    """Every Python-level way to a socket or a new process raises and is recorded.

    zmq makes its sockets in C, so its own entry points are guarded too.
    """
    calls: list[str] = []

    def refuse(name: str):
        def refused(*args, **kwargs):
            calls.append(name)
            raise AssertionError(f"{name} called")
        return refused

    for owner, names in [
        (socket, ["socket", "socketpair", "create_connection", "create_server", "fromfd"]),
        (socket.socket, ["bind", "connect", "connect_ex", "listen"]),
        (subprocess, ["Popen", "run", "call", "check_call", "check_output"]),
        (os, ["fork", "forkpty", "posix_spawn", "posix_spawnp", "system"]),
        (multiprocessing.Process, ["start"]),
        (zmq.Context, ["socket"]),
        (zmq.Socket, ["__init__"]),
    ]:
        for name in names:
            if hasattr(owner, name):
                monkeypatch.setattr(owner, name, refuse(f"{owner.__name__}.{name}"))
    return calls


# -- recording ---------------------------------------------------------------------------------
def test_record_episode_reads_poses_and_model_geometry(random_recording):
    rec, env = random_recording, _env()
    n = rec.steps + 1
    assert rec.usv_xy.shape == (n, 2) and rec.usv_yaw.shape == (n,)
    assert rec.obstacles_xy.shape == (n, 3, 2)
    np.testing.assert_allclose(np.diff(rec.t), constants.CONTROL_TIMESTEP_S, atol=1e-9)
    assert rec.control_timestep_s == pytest.approx(constants.CONTROL_TIMESTEP_S)
    assert rec.usv_xy[0, 1] == pytest.approx(constants.USV_START_Y_M)
    np.testing.assert_allclose(rec.goal_size, constants.GOAL_SIZE_M)
    assert rec.obstacle_radius == pytest.approx(constants.OBSTACLE_RADIUS_M)
    assert rec.hull_radius == pytest.approx(env.task.vessel.hull_radius)
    # The hull mesh: a pentagon, bow at +x, as wide as the hull's 0.5 m beam.
    assert len(rec.hull_outline) == 5
    assert rec.hull_outline[:, 0].max() == pytest.approx(rec.hull_radius, abs=1e-6)
    assert np.ptp(rec.hull_outline[:, 1]) == pytest.approx(0.5, abs=1e-6)
    assert rec.choices is None and rec.choice_names == ()
    assert rec.flags["success"] in (True, False) and rec.flags["scene"] == "path_planning"
    assert (rec.task, rec.method, rec.seed) == ("path_planning", "random", 3)


def test_record_episode_replays_the_same_scene(random_recording):
    again = record_episode(_env(), load_policy("random", seed=1), seed=3, method="random")
    np.testing.assert_array_equal(again.usv_xy, random_recording.usv_xy)
    np.testing.assert_array_equal(again.obstacles_xy, random_recording.obstacles_xy)


def test_scenes_without_obstacles_or_goal():
    no_obstacles = record_episode(_env("goal_approaching"), StubEnsemble(), seed=2,
                                  method="ensemble")
    assert no_obstacles.obstacles_xy.shape == (no_obstacles.steps + 1, 0, 2)
    assert no_obstacles.goal_centre.shape == (2,)
    no_goal = record_episode(_env("obstacle_avoidance"), StubEnsemble(), seed=2,
                             method="ensemble")
    assert no_goal.goal_centre is None and no_goal.obstacles_xy.shape[1] == 3


def test_choices_are_recorded_per_step():
    rec = record_episode(_env(), StubEnsemble(), seed=4, method="ensemble")
    assert rec.choice_names == ("CA", "TA")
    assert rec.choices.shape == (rec.steps,)
    np.testing.assert_array_equal(rec.choices, (np.arange(rec.steps) // 10) % 2)


def test_choices_that_do_not_match_the_steps_are_refused():
    env = _env()
    recorder = EpisodeRecorder(env)
    recorder(env, env.reset())
    recorder(env, env.step(2))
    with pytest.raises(ValueError, match="2 choices for 1 steps"):
        recorder.recording(env, seed=0, flags={}, choices=[0, 1], choice_names=("CA", "TA"))


def test_recording_validates_shapes():
    rec = synthetic(steps=5)
    with pytest.raises(ValueError, match="usv_xy"):
        Recording(**{**_fields(rec), "usv_xy": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="choices"):
        Recording(**{**_fields(rec), "choices": np.full(5, 2)})


def _fields(rec: Recording) -> dict:
    return {name: getattr(rec, name) for name in Recording.__dataclass_fields__}


# -- npz ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("choices", [True, False])
def test_npz_round_trip(tmp_path, choices):
    rec = synthetic(steps=20, choices=choices)
    rec = Recording(**{**_fields(rec), "goal_centre": None if not choices else rec.goal_centre})
    back = Recording.load_npz(rec.save_npz(tmp_path / "rec.npz"))
    for name, value in _fields(rec).items():
        other = getattr(back, name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(other, value)
        else:
            assert other == value, name
    assert [p.name for p in tmp_path.iterdir()] == ["rec.npz"]


@pytest.mark.parametrize(("field", "value", "meaning"), [
    ("control_timestep_s", "0.2", "a number of seconds > 0"),
    ("flags", [1, 2], "a JSON object"),
    ("seed", True, "an integer"),
    ("goal_centre", [1, "a"], "null or a pair of numbers (m)"),
    ("choice_names", "CA", "a list of strings"),
    ("hull_radius", None, "a number of metres > 0"),
])
def test_npz_meta_of_the_wrong_shape_names_file_and_field(tmp_path, field, value, meaning):
    path = synthetic(steps=3).save_npz(tmp_path / "rec.npz")
    with np.load(path) as data:
        contents = {name: data[name] for name in data.files}
    meta = json.loads(str(contents["meta"]))
    contents["meta"] = np.array(json.dumps({**meta, field: value}))
    np.savez(path, **contents)
    with pytest.raises(ValueError, match=rf"{re.escape(str(path))}: recording meta: field "
                                         rf"'{field}' must be {re.escape(meaning)}, got ") as info:
        Recording.load_npz(path)
    assert "\n" not in str(info.value)


def test_round_trip_of_a_recorded_episode(random_recording, tmp_path):
    back = Recording.load_npz(random_recording.save_npz(tmp_path / "r.npz"))
    np.testing.assert_array_equal(back.obstacles_xy, random_recording.obstacles_xy)
    assert back.flags.keys() == random_recording.flags.keys()


def test_load_npz_refuses_other_files(tmp_path):
    cases = {
        "text.npz": lambda p: p.write_text("not an archive"),
        "other.npz": lambda p: np.savez(p, x=np.zeros(3)),
        "array.npy": lambda p: np.save(p, np.zeros(3)),
        "badmeta.npz": lambda p: np.savez(p, meta=np.array('{"format": "something else"}')),
    }
    for name, make in cases.items():
        path = tmp_path / name
        make(path)
        with pytest.raises(ValueError, match=re.escape(str(path))):
            Recording.load_npz(path)
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        Recording.load_npz(tmp_path / "missing.npz")


# -- HTML --------------------------------------------------------------------------------------
URL_ATTRIBUTES = {"src", "href", "srcset", "action", "formaction", "poster", "data", "background",
                  "ping", "manifest", "xlink:href", "content"}


class _Resources(html.parser.HTMLParser):
    """Collects URL-valued attributes, inline styles and inline script text of a page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.urls: list[str] = []
        self.styles: list[str] = []
        self.scripts: list[str] = []
        self._in: str | None = None

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in URL_ATTRIBUTES and value and (name != "content" or "url=" in value):
                self.urls.append(value)
            if name == "style" and value:
                self.styles.append(value)
        self._in = tag if tag in ("script", "style") else None

    def handle_endtag(self, tag):
        self._in = None

    def handle_data(self, data):
        if self._in == "script":
            self.scripts.append(data)
        elif self._in == "style":
            self.styles.append(data)


_LOADERS = re.compile(
    r"""\b(?:fetch|WebSocket|EventSource|importScripts|import|Worker|sendBeacon)"""
    r"""\s*\(\s*(["'`])(.*?)\1"""
    r"""|\.open\s*\(\s*(["'`])[A-Za-z]+\3\s*,\s*(["'`])(.*?)\4"""
)


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for item in value.values():
            yield from _strings(item)
    elif isinstance(value, list | tuple):
        for item in value:
            yield from _strings(item)


def remote_loads(page: str) -> list[str]:
    """Everything in ``page`` that would make the browser load a resource from the network.

    The page embeds three.js, whose source and licence text name http(s) URLs (XML namespaces,
    docs, licences) that are never requested, so a plain text search for "http" says nothing.
    Resources are loaded only through (1) URL attributes of elements (script src, link href,
    img src, iframe, meta refresh, ...), (2) CSS url(...) and @import, (3) loader calls in
    scripts (fetch, XMLHttpRequest.open, WebSocket, EventSource, import(), Worker, beacons)
    given a literal URL, and (4) URLs inside the scene that three.js loaders fetch (textures,
    meshes). Each must be a data: URL or a fragment; anything else is reported.
    """
    parser = _Resources()
    parser.feed(page)
    local = ("data:", "#", "blob:")
    found = [url for url in parser.urls if not url.strip().startswith(local)]
    for style in parser.styles:
        found += [u for u in re.findall(r"url\(\s*['\"]?([^'\")]*)", style)
                  if not u.startswith(local)]
        found += re.findall(r"@import[^;]*", style)
    for script in parser.scripts:
        for match in _LOADERS.finditer(script):
            url = match.group(2) if match.group(2) is not None else match.group(5)
            if not url.startswith(local):
                found.append(url)
    for command in commands(page):
        found += [s for s in _strings(command) if re.match(r"\s*(https?:|//|ftp:|ws:)", s)]
    return found


def test_remote_loads_check_catches_loads():
    page = ('<html><head><link rel="stylesheet" href="https://cdn.example/x.css">'
            '<style>body{background:url(http://example.com/a.png)}</style></head><body>'
            '<img src="//example.com/i.png"><script src="http://example.com/three.js"></script>'
            '<script>fetch("https://example.com/data"); var s = "http://www.w3.org/2000/svg";'
            'x.open("GET", "http://example.com/y"); fetch("data:,ok")</script></body></html>')
    assert remote_loads(page) == [
        "https://cdn.example/x.css", "//example.com/i.png", "http://example.com/three.js",
        "http://example.com/a.png", "https://example.com/data", "http://example.com/y",
    ]


def test_html_is_self_contained(random_html):
    assert remote_loads(random_html) == []
    assert "new MeshCat.Viewer(" in random_html  # the viewer is inline, not loaded


def test_html_animates_every_step(random_recording, random_html):
    rec, animated = random_recording, clips(random_html)
    usv = animated["/meshcat/usv"]
    assert usv["fps"] == pytest.approx(1 / constants.CONTROL_TIMESTEP_S)
    for track in usv["tracks"]:
        assert [k["time"] for k in track["keys"]] == list(range(rec.steps + 1))
    last = next(t for t in usv["tracks"] if t["name"] == ".position")["keys"][-1]["value"]
    np.testing.assert_allclose(last[:2], rec.usv_xy[-1], atol=1e-6)
    for j in range(3):
        (track,) = animated[f"/meshcat/obstacles/{j}"]["tracks"]
        assert len(track["keys"]) == rec.steps + 1
    trail = [path for path in animated if path.startswith("/meshcat/trail/")]
    assert 0.9 * rec.steps <= len(trail) <= rec.steps


def test_html_overlay_names_the_episode(random_recording, random_html):
    outcome = "SUCCESS" if random_recording.flags["success"] else "FAILURE"
    for text in ("path_planning", "random", "seed 3", outcome, 'id="usv-replay-clock"'):
        assert text in random_html


def test_collisions_are_marked_where_they_begin():
    rec = synthetic(steps=20)
    obstacles = rec.obstacles_xy.copy()
    obstacles[5:8, 1] = rec.usv_xy[5:8] + [0.3, 0.0]  # touching in frames 5, 6, 7
    obstacles[12, 2] = rec.usv_xy[12]
    hit = Recording(**{**_fields(rec), "obstacles_xy": obstacles})
    assert meshcat_html.collision_frames(hit) == [5, 12]
    assert meshcat_html.collision_frames(rec) == []
    assert "collided" in meshcat_html._outcome(hit)[1]
    assert meshcat_html.COLLISION in {colour for colour, _ in meshcat_html._legend(hit)}
    assert meshcat_html.COLLISION not in {colour for colour, _ in meshcat_html._legend(rec)}


def _trail_colours(page: str) -> set[int]:
    return {
        c["object"]["materials"][0]["color"] for c in commands(page)
        if c["type"] == "set_object" and c["path"].startswith("/meshcat/trail/")
    }


def test_sixty_second_episode_with_choices_is_small_and_coloured(tmp_path):
    rec = synthetic(steps=300)
    path = write_html(rec, tmp_path / "long.html")
    assert path.stat().st_size < 3 * 1024 * 1024
    page = path.read_text(encoding="utf-8")
    assert len(clips(page)["/meshcat/usv"]["tracks"][0]["keys"]) == 301
    assert _trail_colours(page) == set(meshcat_html.CHOICE_COLOURS)
    assert "CA chosen" in page and "TA chosen" in page and remote_loads(page) == []


def test_trail_has_one_colour_without_choices(random_html):
    assert _trail_colours(random_html) == {meshcat_html.TRAIL}


def test_fps_must_be_positive(tmp_path):
    with pytest.raises(ValueError, match="fps"):
        write_html(synthetic(steps=3), tmp_path / "x.html", fps=0)


# -- writing safely ----------------------------------------------------------------------------
def test_bad_output_places_raise_clear_errors(tmp_path):
    rec = synthetic(steps=3)
    missing = tmp_path / "no" / "such" / "dir" / "r.html"
    with pytest.raises(FileNotFoundError, match=re.escape(str(missing))):
        write_html(rec, missing)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="not a directory"):
        write_html(rec, tmp_path / "file" / "r.html")
    with pytest.raises(ValueError, match="is a directory"):
        write_html(rec, tmp_path)
    if sys.platform.startswith("linux"):  # sysfs refuses new files, even to root
        with pytest.raises(ValueError, match=re.escape("/sys/r.html")):
            write_html(rec, "/sys/r.html")


def test_failed_write_keeps_the_existing_file(tmp_path, monkeypatch):
    target = tmp_path / "replay.html"
    target.write_text("old replay")

    def broken(vis, recording):
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(meshcat_html, "_draw_scene", broken)
    with pytest.raises(RuntimeError, match="drawing failed"):
        write_html(synthetic(steps=3), target)
    assert target.read_text() == "old replay"
    assert [p.name for p in tmp_path.iterdir()] == ["replay.html"]


def test_interrupted_rename_keeps_the_existing_file(tmp_path, monkeypatch):
    target = tmp_path / "replay.html"
    target.write_text("old replay")

    def no_rename(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", no_rename)
    with pytest.raises(OSError, match="disk gone"):
        write_html(synthetic(steps=3), target)
    assert target.read_text() == "old replay"
    assert [p.name for p in tmp_path.iterdir()] == ["replay.html"]


def test_the_guard_catches_what_a_meshcat_server_needs(no_sockets_or_processes):
    with pytest.raises(AssertionError):
        meshcat.Visualizer()  # meshcat's own way: start a server process, then connect to it
    with pytest.raises(AssertionError):
        zmq.Context().socket(zmq.REQ)
    assert no_sockets_or_processes == ["subprocess.Popen", "Context.socket"]


def test_writing_a_replay_opens_no_socket_and_starts_no_process(no_sockets_or_processes,
                                                                  tmp_path):
    path = write_html(synthetic(steps=30), tmp_path / "a.html")
    assert no_sockets_or_processes == []
    assert len(clips(path.read_text(encoding="utf-8"))["/meshcat/usv"]["tracks"][0]["keys"]) == 31


def test_concurrent_replays_both_succeed(tmp_path):
    paths = [tmp_path / f"{i}.html" for i in range(2)]
    errors: list[BaseException] = []

    def write(path):
        try:
            write_html(synthetic(steps=30), path)
        except BaseException as err:  # collected for the assertion below
            errors.append(err)

    threads = [threading.Thread(target=write, args=(p,)) for p in paths]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert errors == []
    for path in paths:
        assert len(clips(path.read_text(encoding="utf-8"))["/meshcat/usv"]["tracks"][0]["keys"]) \
            == 31


# -- entry points ------------------------------------------------------------------------------
def test_replay_to_html_and_html_from_npz(tmp_path):
    rec = replay_to_html("random", "goal_approaching", 5, tmp_path / "r.html")
    assert rec.task == "goal_approaching" and rec.method == "random" and rec.seed == 5
    first = tmp_path.joinpath("r.html").read_text(encoding="utf-8")
    html_from_npz(rec.save_npz(tmp_path / "r.npz"), tmp_path / "again.html")
    again = tmp_path.joinpath("again.html").read_text(encoding="utf-8")
    assert clips(first)["/meshcat/usv"] == clips(again)["/meshcat/usv"]


def test_replay_to_html_checks_the_target_first(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing"):
        replay_to_html("random", "path_planning", 0, tmp_path / "missing" / "r.html")


# -- wind and waves ----------------------------------------------------------------------------
def _weather(rec: Recording, wind=(3.0, 4.0), sea=True) -> Recording:
    """``rec`` in a 5 m/s wind blowing to 53 deg and a JONSWAP sea of 16 components."""
    waves = SeaState(7, (0.375, 2.5, 3.3), direction=0.7, components=16).realize(
        np.random.RandomState(5)) if sea else None
    return Recording(**{**_fields(rec), "wind_velocity": wind, "waves": waves})


def _set_object(page: str, path: str) -> dict:
    (command,) = [c for c in commands(page) if c["type"] == "set_object" and c["path"] == path]
    return command["object"]


def _floats(attribute: dict) -> np.ndarray:
    return np.frombuffer(attribute["array"].data, dtype=np.float32).reshape(-1, 3)


def test_the_recorded_weather_is_the_one_the_environment_drew():
    env = suite.load("usv", "path_planning_storm", task_kwargs={"random": 4})
    recorder = EpisodeRecorder(env)
    env.reset()
    recorder(env)
    for _ in range(3):
        env.step(2)
        recorder(env)
    weather, held = env.task.weather, env.physics.weather
    rec = recorder.recording(env, seed=4, flags=env.task.flags.as_dict())
    assert rec.waves is weather.waves
    np.testing.assert_array_equal(rec.wind_velocity, weather.wind.mean_velocity)
    np.testing.assert_array_equal(held.winds[0], weather.wind.mean_velocity)
    np.testing.assert_array_equal(held.gusts[0], weather.wind.gust_rows())
    np.testing.assert_array_equal(held.waves[0], weather.waves.rows(env.task.core.vessel.draft))
    calm = _env()
    calm.reset()
    assert calm.task.weather == (None, None)


def test_waves_replay_moves_the_surface_with_the_wave_field():
    rec = _weather(synthetic(steps=40), wind=None)
    page = meshcat_html.render_html(rec)
    assert "/meshcat/arena/water" not in {c.get("path") for c in commands(page)}
    attributes = _set_object(page, "/meshcat/sea/surface")["geometries"][0]["data"]["attributes"]
    vertices = _floats(attributes["position"])
    n = meshcat_html.SURFACE_POINTS
    assert vertices.shape == (n * n, 3)
    half = constants.ARENA_HALF_SIZE_M
    np.testing.assert_allclose(vertices[[0, -1], :2], [[-half, -half], [half, half]])
    script = re.search(r'<script id="usv-replay-sea"[^>]*data-peak="([^"]+)"[^>]*>'
                       r'.*?atob\("([^"]*)"\)', page, re.S)
    peak, levels = float(script.group(1)), meshcat_html.SURFACE_LEVELS
    table = np.frombuffer(base64.b64decode(script.group(2)), "<i2").reshape(len(rec.t), n * n)
    eta = table * (peak / levels)
    frames, points = [0, 7, 23, 40], [0, 5, 300, n * n - 1]
    expected = rec.waves.elevation(vertices[points, 0][None], vertices[points, 1][None],
                                   rec.t[frames][:, None])
    np.testing.assert_allclose(eta[np.ix_(frames, points)], expected, rtol=0,
                               atol=0.5 * peak / levels + 1e-9)
    assert np.abs(expected).max() > 0.05  # a sea that moves the surface by centimetres
    assert peak == pytest.approx(np.abs(rec.waves.elevation(
        vertices[:, 0][None], vertices[:, 1][None], rec.t[:, None])).max(), rel=1e-6)
    # The first frame is drawn as the mesh: eta under the surface's top by the peak.
    np.testing.assert_allclose(vertices[:, 2], meshcat_html.SURFACE_TOP_M - peak + eta[0],
                               atol=1e-4)
    assert "wave crest" in page and remote_loads(page) == []


def test_wind_replay_has_an_arrow_downwind_scaled_by_the_mean_speed():
    rec = _weather(synthetic(steps=10), sea=False)
    page = meshcat_html.render_html(rec)
    vertices = _floats(_set_object(page, "/meshcat/wind")["geometries"][0]["data"]["attributes"]
                       ["position"])
    length = vertices[:, 0].max() - vertices[:, 0].min()
    assert length == pytest.approx(5.0 * meshcat_html.WIND_ARROW_M_PER_M_S)
    assert vertices[np.argmax(vertices[:, 0]), 1] == 0.0  # the tip on the arrow's axis, +x
    (placed,) = [c for c in commands(page)
                 if c["type"] == "set_transform" and c["path"] == "/meshcat/wind"]
    matrix = np.array(placed["matrix"]).reshape(4, 4).T  # column-major
    np.testing.assert_allclose(matrix[:2, 0], [0.6, 0.8], atol=1e-6)  # +x along the wind
    np.testing.assert_allclose(matrix[:2, 3], meshcat_html.WIND_ARROW_CENTRE_M)
    assert "mean wind 5.0 m/s" in page and "usv-replay-sea" not in page
    assert "/meshcat/arena/water" in {c.get("path") for c in commands(page)}


def _structure(page: str) -> list[tuple]:
    return [(c["type"], c.get("path"), c.get("property")) for c in commands(page)]


def test_calm_replays_draw_neither_wind_nor_sea():
    calm = synthetic(steps=20)
    stormy = _weather(calm)
    calm_page, stormy_page = (meshcat_html.render_html(rec) for rec in (calm, stormy))
    assert not any(path and path.startswith(("/meshcat/sea", "/meshcat/wind"))
                   for _, path, _ in _structure(calm_page))
    assert "usv-replay-sea" not in calm_page
    assert {meshcat_html.WIND, meshcat_html.CREST}.isdisjoint(
        colour for colour, _ in meshcat_html._legend(calm))
    # With the weather taken away, the stormy episode's page is the calm one's.
    extra = {("set_object", "/meshcat/sea/surface", None), ("set_object", "/meshcat/wind", None),
             ("set_transform", "/meshcat/wind", None)}
    kept = [s for s in _structure(stormy_page) if s not in extra]
    assert [s for s in _structure(calm_page) if s[1] != "/meshcat/arena/water"] == kept
    assert calm_page.count("<script") == stormy_page.count("<script") - 1


def test_npz_round_trip_keeps_the_weather(tmp_path):
    rec = _weather(synthetic(steps=10))
    back = Recording.load_npz(rec.save_npz(tmp_path / "storm.npz"))
    np.testing.assert_array_equal(back.wind_velocity, rec.wind_velocity)
    for name in ("omega", "amplitude", "direction", "phase"):
        np.testing.assert_array_equal(getattr(back.waves, name), getattr(rec.waves, name))
    calm = Recording.load_npz(synthetic(steps=10).save_npz(tmp_path / "calm.npz"))
    assert calm.wind_velocity is None and calm.waves is None
