"""The examples without a test of their own run to the end and print their figures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(*args: str) -> str:
    done = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_scene_checks_prints_the_tracker_gain_and_the_obstacles_closest_approach():
    out = _run(str(EXAMPLES / "scene_checks.py"))
    assert "obstacle position RMSE at 0.2 m noise" in out
    assert "closest obstacle centre distance in 1000 episodes" in out


def test_the_pvs_comparison_plots_every_manoeuvre(tmp_path):
    out = _run(str(EXAMPLES / "pvs_comparison.py"), "--out", str(tmp_path))
    plots = sorted(p.name for p in tmp_path.glob("pvs_*.png"))
    assert plots == ["pvs_A_straight.png", "pvs_B_turn_25_100.png", "pvs_C_turn_0_100.png",
                     "pvs_D_stop.png", "pvs_E_reverse.png"]
    assert "E_reverse" in out
