"""The application layer: observation views, method loading and the training CLI."""

import json
import shutil

import numpy as np
import pytest

from usv_mujoco import cli, suite
from usv_mujoco.methods import (
    SUB_AGENTS,
    TRAINING,
    ObservationView,
    load_method,
    scene_view,
)
from usv_mujoco.suite.usv import SCENE_OBSERVATIONS


def test_view_scales_positions_and_makes_obstacles_relative():
    env = suite.load("usv", "path_planning", task_kwargs={"random": 0})
    obs = env.reset().observation
    view = scene_view("path_planning")
    flat = view(obs)
    assert flat.dtype == np.float32 and flat.shape == (view.size(env.observation_spec()),)
    own = obs["usv_positions"][-1]
    n_own = obs["usv_positions"].size
    np.testing.assert_allclose(flat[:n_own], obs["usv_positions"].ravel() / 10.0, rtol=1e-6)
    start = n_own + 2 + 3
    rel = (obs["obstacle_positions"] - own).ravel() / 10.0
    np.testing.assert_allclose(flat[start : start + rel.size], rel, rtol=1e-5, atol=1e-6)


def test_sub_scene_keys_have_the_same_layout_in_the_main_scene():
    """A sub-agent trained in its scene reads the main scene's entries of the same layout."""
    main_spec = suite.load("usv", "path_planning").observation_spec()
    for sub in ("obstacle_avoidance", "goal_approaching"):
        sub_spec = suite.load("usv", sub).observation_spec()
        assert scene_view(sub).keys == SCENE_OBSERVATIONS[sub] == tuple(sub_spec)
        for key in sub_spec:
            assert sub_spec[key].shape == main_spec[key].shape, key
            np.testing.assert_array_equal(sub_spec[key].minimum, main_spec[key].minimum)
            np.testing.assert_array_equal(sub_spec[key].maximum, main_spec[key].maximum)


def test_unknown_method_lists_valid_ones():
    with pytest.raises(ValueError, match="valid methods"):
        load_method("a_star")
    assert ObservationView(["heading"]).keys == ("heading",)


def test_missing_policies_give_a_clear_error(tmp_path, capsys):
    assert cli.main(["evaluate", "--methods", "per_ddqn", "--episodes", "1",
                     "--policies", str(tmp_path), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "per_ddqn") in err and "manifest.json" in err


@pytest.mark.slow
def test_every_method_trains_through_the_cli_and_resumes(tmp_path):
    policies = tmp_path / "policies"
    for method in [*SUB_AGENTS, "ensemble", "per_ddqn", "dueling_dqn"]:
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
        if method in SUB_AGENTS:
            shutil.copytree(out / "policy", policies / method)
        else:
            shutil.copytree(out / "policy", policies / method)
    for method in ("ensemble", "linear_voting", "rank_voting", "per_ddqn", "dueling_dqn"):
        policy = load_method(method, policies)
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


def test_training_budgets_follow_the_paper():
    assert TRAINING["obstacle_avoidance"].episodes == 800
    assert TRAINING["ensemble"].episodes == 800
    assert TRAINING["per_ddqn"].episodes == 2400
    assert TRAINING["obstacle_avoidance"].config.learning_rate == 5e-4
    assert TRAINING["goal_approaching"].config.hidden_sizes == (32, 32, 16)
