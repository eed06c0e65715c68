"""What ``train`` writes is what ``evaluate``, ``replay`` and ``sweep`` read (issue 33, item 13):
a ``--seed`` run's directory, a group's ``DIR/seed-<s>`` and a group's ``DIR`` (every seed)."""

from __future__ import annotations

import json

import pytest

from usv_mujoco import cli

TRAIN = ["train", "--method", "per_ddqn", "--episodes", "2", "--quiet",
         "--validation-episodes", "1"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A ``--seed`` run and a ``--seeds 0,1`` group of per_ddqn, two episodes each."""
    root = tmp_path_factory.mktemp("runs")
    assert cli.main([*TRAIN, "--seed", "0", "--out", str(root / "single")]) == 0
    assert cli.main([*TRAIN, "--seeds", "0,1", "--out", str(root / "group")]) == 0
    return root


def _evaluate(policies, *extra):
    return ["evaluate", "--methods", "per_ddqn", "--episodes", "2", "--workers", "1",
            "--quiet", "--policies", str(policies), *extra]


@pytest.mark.parametrize("layout", ["single", "single/policy", "group/seed-1"])
def test_evaluate_replay_and_sweep_read_one_run(runs, tmp_path, layout):
    policies = runs / layout
    report = tmp_path / "eval.json"
    assert cli.main(_evaluate(policies, "--json", str(report))) == 0
    assert json.loads(report.read_text())["methods"]["per_ddqn"]["episodes"] == 2
    html = tmp_path / "r.html"
    assert cli.main(["replay", "--method", "per_ddqn", "--policies", str(policies),
                     "--out", str(html)]) == 0 and html.exists()
    assert cli.main(["sweep", "--axis", "mass=1x", "--methods", "per_ddqn", "--episodes", "1",
                     "--workers", "1", "--quiet", "--policies", str(policies),
                     "--out", str(tmp_path / "S")]) == 0
    assert (tmp_path / "S" / "results.json").exists()


def test_a_groups_directory_is_read_seed_by_seed(runs, tmp_path, capsys):
    group = runs / "group"
    report = tmp_path / "eval.json"
    assert cli.main(_evaluate(group, "--json", str(report))) == 0
    out = capsys.readouterr().out
    assert f"policies {group / 'seed-0'} (training seed 0)" in out and "training seed 1" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval.seed-0.json", "eval.seed-1.json"]
    assert cli.main(["replay", "--method", "per_ddqn", "--policies", str(group),
                     "--out", str(tmp_path / "r.html")]) == 0
    assert (tmp_path / "r.seed-0.html").exists() and (tmp_path / "r.seed-1.html").exists()
    assert cli.main(["sweep", "--axis", "mass=1x", "--methods", "per_ddqn", "--episodes", "1",
                     "--workers", "1", "--quiet", "--policies", str(group),
                     "--out", str(tmp_path / "S")]) == 0
    assert sorted(p.name for p in (tmp_path / "S").iterdir()) == ["seed-0", "seed-1"]


def test_a_run_of_another_method_is_refused_naming_both(runs, tmp_path, capsys):
    code = cli.main(["evaluate", "--methods", "dueling_dqn", "--episodes", "1", "--workers",
                     "1", "--quiet", "--policies", str(runs / "single")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "is a training run of 'per_ddqn', not of 'dueling_dqn'" in err


def test_the_policies_help_names_the_layouts(capsys):
    for command in ("evaluate", "replay", "sweep"):
        with pytest.raises(SystemExit):
            cli.main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "a training run's directory (train --seed" in text
        assert "a group's directory (train --seeds" in text


def test_an_ensembles_run_reads_the_sub_agents_it_was_trained_with(tmp_path, capsys):
    """A training run holds no sub-agents: they are the shipped ones ``train`` read."""
    run = tmp_path / "ensemble"
    assert cli.main(["train", "--method", "ensemble", "--episodes", "2", "--quiet",
                     "--validation-episodes", "1", "--seed", "0", "--out", str(run)]) == 0
    assert cli.main(["evaluate", "--methods", "ensemble", "--episodes", "2", "--workers", "1",
                     "--quiet", "--policies", str(run)]) == 0
    assert "ensemble " in capsys.readouterr().out
