"""A replay plays in a real browser: headless Chromium opens it from disk, networking disabled.

Two screenshots at different virtual times must differ (the animation plays on open) and each
must show the scene: the arena framed where the camera should put it, the water, the hull
and the obstacles in the colours the replay draws them with. Chromium is required: CI
installs it, so a missing browser fails the test instead of skipping it.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from usv_mujoco import suite
from usv_mujoco.experiments.methods.registry import load_policy
from usv_mujoco.experiments.runs.replays import record_episode
from usv_mujoco.render import meshcat_html, write_html
from usv_mujoco.suite import constants

CHROMIUM = Path("/usr/bin/chromium")
WINDOW_PX = 800
TOLERANCE = 40
"""Largest per-channel difference (0-255) for a pixel to count as a given colour."""


def screenshot(page: Path, png: Path, budget_ms: int, profile: Path) -> np.ndarray:
    """RGB pixels of ``page`` after ``budget_ms`` of virtual time."""
    command = [
        str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
        "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
        "--disable-background-networking", f"--user-data-dir={profile}",
        # No network: every host name fails to resolve and every request goes to a dead proxy.
        "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
        f"--virtual-time-budget={budget_ms}", f"--screenshot={png}",
        f"--window-size={WINDOW_PX},{WINDOW_PX}", page.as_uri(),
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert png.is_file(), f"chromium wrote no screenshot (exit {result.returncode}):\n" + (
        result.stderr[-2000:]
    )
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def near(pixels: np.ndarray, colour: int) -> np.ndarray:
    rgb = np.array([(colour >> 16) & 0xFF, (colour >> 8) & 0xFF, colour & 0xFF])
    return (np.abs(pixels - rgb) <= TOLERANCE).all(axis=-1)


def arena_edge_px() -> tuple[int, int]:
    """Where the arena's west and east edges fall on screen (camera frames VIEW_HALF_SIZE_M)."""
    scale = (WINDOW_PX / 2) / meshcat_html.VIEW_HALF_SIZE_M
    offset = constants.ARENA_HALF_SIZE_M * scale
    return round(WINDOW_PX / 2 - offset), round(WINDOW_PX / 2 + offset)


def replay_frames(tmp_path, task: str) -> tuple[np.ndarray, np.ndarray]:
    """Screenshots at 1 s and 5 s of the replay of a random policy's episode of ``task``."""
    if not CHROMIUM.is_file():
        pytest.fail(f"{CHROMIUM} not found: install Chromium (CI does) to run the browser test")
    env = suite.load("usv", task, task_kwargs={"random": 0, "terminate_on_collision": False})
    recording = record_episode(env, load_policy("random", seed=1), seed=3, method="random")
    page = write_html(recording, tmp_path / f"{task}.html")
    early, late = (screenshot(page, tmp_path / f"{ms}.png", ms, tmp_path / f"profile{ms}")
                   for ms in (1000, 5000))
    return early, late


@pytest.mark.slow
def test_replay_plays_in_headless_chromium(tmp_path):
    early, late = replay_frames(tmp_path, "path_planning")
    changed = (np.abs(early - late) > 30).any(axis=-1).sum()
    assert changed > 500, f"only {changed} pixels changed between 1 s and 5 s: no animation?"

    west, east = arena_edge_px()
    inside = (slice(west + 8, east - 8),) * 2
    for pixels in (early, late):
        arena = pixels[inside]
        assert near(arena, meshcat_html.WATER).mean() > 0.5, "no arena water: scene not drawn?"
        assert near(arena, meshcat_html.HULL).sum() >= 50, "no hull in view"
        assert near(arena, meshcat_html.OBSTACLE).sum() >= 300, "no obstacles in view"
        # The camera frames the arena: its border is where the view puts the edges.
        row = near(pixels[WINDOW_PX // 2], meshcat_html.BORDER)
        for edge in (west, east):
            assert row[edge - 3:edge + 4].any(), f"arena edge not at x={edge} px"


@pytest.mark.slow
def test_storm_replay_shows_the_wind_and_moving_waves(tmp_path):
    early, late = replay_frames(tmp_path, "path_planning_storm")
    west, east = arena_edge_px()
    # The north-west quarter holds no arrow and, in the first seconds, no vessel: what changes
    # there is the sea.
    quarter = (slice(west + 8, WINDOW_PX // 2), slice(west + 8, WINDOW_PX // 2))
    changed = (np.abs(early[quarter] - late[quarter]) > 10).any(axis=-1).mean()
    assert changed > 0.3, f"only {changed:.0%} of the sea changed between 1 s and 5 s"
    for pixels in (early, late):
        arena = pixels[(slice(west + 8, east - 8),) * 2]
        assert near(arena, meshcat_html.WIND).sum() >= 300, "no wind arrow in view"
        assert near(arena, meshcat_html.HULL).sum() >= 50, "no hull in view"
