"""Training a method through the CLI, resuming it, and loading what it trained."""

import json
import shutil

import pytest

from usv_mujoco import cli, suite
from usv_mujoco.experiments import registry
from usv_mujoco.experiments.registry import load_policy


def test_missing_policies_give_a_clear_error(tmp_path, capsys):
    assert cli.main(["evaluate", "--methods", "per_ddqn", "--episodes", "1",
                     "--policies", str(tmp_path), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "per_ddqn") in err and "manifest.json" in err


@pytest.mark.slow
def test_every_method_trains_through_the_cli_and_resumes(tmp_path):
    policies = tmp_path / "policies"
    for method in registry.TRAINABLE:
        out = tmp_path / method
        base = ["train", "--method", method, "--seed", "1", "--out", str(out), "--quiet",
                "--policies", str(policies), "--checkpoint-every", "1",
                "--validation-episodes", "2"]
        assert cli.main([*base, "--episodes", "2"]) == 0
        assert cli.main([*base, "--episodes", "3", "--resume"]) == 0
        rows = (out / "metrics.csv").read_text().strip().splitlines()
        assert len(rows) == 1 + 3
        assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        manifest = json.loads((out / "policy" / "manifest.json").read_text())
        assert manifest["method"] == method and manifest["episodes"] == 3
        assert manifest["training_command"].startswith("usv-mujoco train")
        for key in ("seed", "package_version", "wall_time_s", "final_training_success",
                    "validation_success", "hyperparameters", "observation_keys"):
            assert key in manifest, key
        shutil.copytree(out / "policy", policies / method)
    for method in ("ensemble", "linear_voting", "rank_voting", "per_ddqn", "dueling_dqn"):
        policy = load_policy(method, policies)
        env = suite.load("usv", "path_planning", task_kwargs={"random": 0})
        assert 0 <= policy.act(env.reset().observation) < 5


def test_training_is_deterministic(tmp_path):
    for run in ("a", "b"):
        assert cli.main(["train", "--method", "goal_approaching", "--episodes", "3",
                         "--seed", "2", "--out", str(tmp_path / run), "--quiet",
                         "--validation-episodes", "3"]) == 0
    strip = [
        [",".join(row.split(",")[:-1]) for row in (tmp_path / r / "metrics.csv").read_text()
         .splitlines()]
        for r in ("a", "b")
    ]
    assert strip[0] == strip[1]
