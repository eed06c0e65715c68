"""The readings table: generated from the code, every switch in it, its copy in the manual."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

from usv_mujoco.experiments.methods import readings, registry
from usv_mujoco.experiments.methods.switches import SWITCH_VALUES
from usv_mujoco.suite import constants
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.views import scene_view

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("docs_generate", ROOT / "docs" / "generate.py")
generate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(generate)


def _row(table: str, setting: str) -> list[str]:
    line = next(line for line in table.splitlines() if line.startswith(f"| {setting} |"))
    return [cell.strip() for cell in line.strip("|").split(" | ")]


def test_the_manuals_copy_is_what_the_code_writes():
    page = ROOT / "docs" / "concepts" / "profiles.md"
    assert generate.found(page.read_text())["readings"] == readings.readings_table() + "\n"
    assert not [p for p in generate.stale(ROOT) if p.endswith(": readings")]


def test_every_row_gives_how_the_paper_gives_it_and_both_profiles():
    table = readings.readings_table()
    rows = table.splitlines()[2:]
    assert len(rows) == len(readings.ROWS)
    for row in readings.ROWS:
        assert row.status.split(";")[0].split(":")[0].split(" (")[0] in (
            readings.PRINTED, readings.READING, readings.NOT_PRINTED)
    for switch in SWITCH_VALUES:
        assert f"`{switch}" in table or f"--switch {switch}=" in table, switch


def test_the_profiles_columns_are_read_from_the_code(monkeypatch):
    sizes = _row(readings.readings_table(), "Observation sizes")
    for column, name in ((3, "paper"), (4, "default")):
        views = [scene_view(s, registry.PROFILES[name].scenes) for s in readings.SCENE_ORDER]
        expected = ", ".join(str(v.size(observation_spec(v.keys))) for v in views)
        assert sizes[column].startswith(f"({expected})")
    assert _row(readings.readings_table(), "Decision step")[3] == "0.2 s"
    monkeypatch.setattr(constants, "GOAL_CENTRE_Y_M", 7.5)
    assert _row(readings.readings_table(), "Goal's y")[3] == "7.5 m"
    schedules = _row(readings.readings_table(), "The baselines' exploration and PER schedules")
    assert "per_ddqn: epsilon over 20,000, beta 0.4 -> 1 over 200,000" in schedules[3]
    main = registry.PROFILES["paper"].with_switch("baseline_schedules", "main")
    monkeypatch.setitem(registry.PROFILES, "paper", main)
    moved = _row(readings.readings_table(), "The baselines' exploration and PER schedules")
    assert "per_ddqn: epsilon over 10,000, beta 0.4 -> 1 over 75,000" in moved[3]
    assert dataclasses.replace(main, name="paper") != registry.PROFILES["default"]


def test_beta_at_each_shipped_snapshot_comes_from_its_manifest():
    cell = _row(readings.readings_table(), "Beta where the shipped policy was snapshotted")[4]
    assert "ensemble 0.71 (38,826 / 75,000)" in cell  # the default ensemble never reaches 1
