"""--switch: the settings the paper prints that no shipped policy follows, set from the CLI."""

from __future__ import annotations

import json

from usv_mujoco import cli
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.io import copy_tree

TINY = ["train", "--method", "goal_approaching", "--episodes", "2", "--quiet",
        "--validation-episodes", "1", "--checkpoint-every", "1"]


def test_train_records_a_moved_switch_and_trains_with_it(tmp_path):
    out = tmp_path / "run"
    assert cli.main([*TINY, "--out", str(out), "--profile", "paper", "--switch",
                     "loss=squared"]) == 0
    manifest = json.loads((out / "policy" / "manifest.json").read_text())
    assert manifest["hyperparameters"]["loss"] == "squared"
    assert manifest["profile"]["name"] == "paper with loss=squared"
    assert manifest["profile"]["switches"]["loss"] == "squared"


def test_a_policy_trained_with_a_moved_switch_is_refused_with_advice_that_works(tmp_path, capsys):
    policies = tmp_path / "policies"
    copy_tree(default_policies_dir(), policies)
    manifest = policies / "per_ddqn" / "manifest.json"
    record = json.loads(manifest.read_text())
    record["profile"]["switches"]["baseline_schedules"] = "main"
    manifest.write_text(json.dumps(record))
    evaluate = ["evaluate", "--methods", "per_ddqn", "--episodes", "1", "--workers", "1",
                "--quiet", "--policies", str(policies)]
    assert cli.main(evaluate) == 2
    err = capsys.readouterr().err
    assert "baseline_schedules='main'" in err
    assert "--profile default --switch baseline_schedules=main" in err
    assert cli.main([*evaluate, "--switch", "baseline_schedules=main"]) == 0
    # the shipped ones, trained before the switch existed, read as its earlier value
    assert cli.main([*evaluate[:-2]]) == 0


def test_a_bad_switch_names_the_valid_ones(tmp_path, capsys):
    assert cli.main([*TINY, "--out", str(tmp_path / "a"), "--switch", "loss=l1"]) == 2
    assert "--switch loss takes ['huber', 'squared'], got 'l1'" in capsys.readouterr().err
    assert cli.main([*TINY, "--out", str(tmp_path / "b"), "--switch", "speed=1"]) == 2
    assert "--switch takes NAME=VALUE with NAME one of" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
