"""The main job: the report has both tables, its images exist, reruns reuse finished pieces."""

import json
import re

import pytest

from usv_mujoco import cli
from usv_mujoco.experiments.loaders import default_policies_dir
from usv_mujoco.experiments.registry import PAPER_METHODS

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_reproduce_writes_a_complete_report_and_reuses_pieces(tmp_path):
    out = tmp_path / "report"
    argv = ["reproduce", "--out", str(out), "--episodes", "3", "--variant-episodes", "2",
            "--workers", "1", "--quiet"]
    assert cli.main(argv) == 0
    report = (out / "report.md").read_text()
    assert "## Table 3" in report and "## Table 4" in report
    for method in PAPER_METHODS:
        assert f"| {method} |" in report
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(images) >= 2
    for image in images:
        assert (out / image).read_bytes()[:8] == PNG, image
    links = re.findall(r"\]\((replays/[^)]+\.html)\)", report)
    assert len(links) == len(PAPER_METHODS)
    for link in links:
        assert (out / link).stat().st_size > 10_000
    evaluation = json.loads((out / "evaluation_path_planning.json").read_text())
    assert evaluation["episodes"] == 3 and set(evaluation["methods"]) == set(PAPER_METHODS)
    assert "Versions:" in report and "reproduce --out" in report

    assert cli.main(argv) == 0  # everything reused this time
    rerun = (out / "report.md").read_text()
    rows = re.findall(r"^\| (evaluate|trajectory|HTML)[^|]*\| [\d.]+ \| (\w+) \|$", rerun, re.M)
    assert rows and all(reused == "yes" for _, reused in rows)


def test_shipped_policies_load_and_match_the_suite():
    from usv_mujoco.experiments.registry import METHODS, load_policy

    manifests = sorted(default_policies_dir().glob("*/manifest.json"))
    assert {m.parent.name for m in manifests} >= {
        "obstacle_avoidance", "goal_approaching", "ensemble", "per_ddqn", "dueling_dqn"
    }
    for manifest in manifests:
        data = json.loads(manifest.read_text())
        for key in ("training_command", "seed", "episodes", "wall_time_s", "package_version",
                    "final_training_success", "validation_success"):
            assert key in data, (manifest, key)
    for method in METHODS:
        assert load_policy(method) is not None  # checks keys and sizes against the suite


@pytest.mark.slow
def test_reproduce_with_training_trains_every_method_first(tmp_path):
    out = tmp_path / "trained"
    assert cli.main(["reproduce", "--out", str(out), "--train", "--train-episodes", "2",
                     "--episodes", "2", "--variant-episodes", "2", "--replays", "0",
                     "--validation-episodes", "2",
                     "--workers", "1", "--quiet"]) == 0
    for method in ("obstacle_avoidance", "goal_approaching", "ensemble", "per_ddqn",
                   "dueling_dqn"):
        manifest = json.loads((out / "policies" / method / "manifest.json").read_text())
        assert manifest["episodes"] == 2 and manifest["method"] == method
    report = (out / "report.md").read_text()
    assert "this run" in report and (out / "learning_curves.png").read_bytes()[:8] == PNG
