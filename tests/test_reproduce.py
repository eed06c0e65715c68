"""The main job: the report has both tables, its images exist, reruns reuse finished pieces."""

import dataclasses
import json
import re
import shutil

import pytest

from usv_mujoco import cli
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.experiments.methods.registry import PAPER_METHODS, load_policy
from usv_mujoco.experiments.paper import reproduce
from usv_mujoco.experiments.runs import evaluation, seeds
from usv_mujoco.experiments.runs.pieces import Pieces
from usv_mujoco.experiments.runs.records import EpisodeResult, Evaluation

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


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_shipped_policies_load_and_match_the_suite(profile):
    from usv_mujoco.experiments.methods.registry import METHODS, load_policy

    manifests = sorted(default_policies_dir(profile).glob("*/manifest.json"))
    assert {m.parent.name for m in manifests} >= {
        "obstacle_avoidance", "goal_approaching", "ensemble", "per_ddqn", "dueling_dqn"
    }
    for manifest in manifests:
        data = json.loads(manifest.read_text())
        if data["method"] not in registry.TRAINABLE:  # a voting rule names its sub-agents
            assert data["sub_agents"] == list(registry.SUB_AGENTS)
            continue
        for key in ("training_command", "seed", "episodes", "wall_time_s", "package_version",
                    "final_training_success", "validation_success"):
            assert key in data, (manifest, key)
        assert data["profile"]["name"] == profile
    for method in METHODS:  # the profile's own, found without a directory; keys and sizes
        assert load_policy(method, under=profile) is not None  # checked against the suite


@pytest.mark.slow
def test_reproduce_trains_every_method_over_seeds_and_ships_the_best_validated(tmp_path):
    out = tmp_path / "trained"
    argv = ["reproduce", "--out", str(out), "--train", "--training-seeds", "2",
            "--train-episodes", "2", "--episodes", "2", "--variant-episodes", "2",
            "--replays", "0", "--validation-episodes", "2", "--workers", "2", "--quiet",
            "--levers"]
    assert cli.main(argv) == 0
    record = json.loads((out / "seeds.json").read_text())
    assert record["training_seeds"] == [0, 1]
    for method in registry.TRAINABLE:
        shipped = json.loads((out / "policies" / method / "manifest.json").read_text())
        assert shipped["episodes"] == 2 and shipped["method"] == method
        scores = {seed: json.loads((out / "seeds" / str(seed) / "policies" / method
                                    / "manifest.json").read_text())["validation_success"]
                  for seed in (0, 1)}
        best = max((0, 1), key=lambda seed: (scores[seed], -seed))
        assert shipped["seed"] == best == record["selection"][method]["seed"]
        assert shipped["selection"]["validation_success"] == {str(s): v
                                                               for s, v in scores.items()}
    ensemble = out / "policies" / "ensemble"
    assert sorted(p.name for p in (ensemble / "sub_agents").iterdir()) == sorted(
        registry.SUB_AGENTS)
    assert load_policy("ensemble", out / "policies") is not None
    across = record["across_seeds"]
    assert set(across) == {"rank_voting", "linear_voting", "ensemble", "per_ddqn",
                           "dueling_dqn"}
    assert set(across["ensemble"]["by_seed"]) == {"0", "1"}
    assert record["profile"]["name"] == "default"
    variants = {"main_reward", "avoidance_start", "observations", "sees_proposals"}
    assert {row["switch"] for name, row in record["ablations"].items()
            if name.startswith("default with ") and not row["lever"]} == variants
    levers = {name: row for name, row in record["ablations"].items() if row.get("lever")}
    assert sorted(levers) == ["default with min_control_steps=3",
                              "default with min_control_steps=5",
                              "default with sub_agent_episodes=1600"]
    held = json.loads((out / "ablations" / "min_control_steps=3" / "1" / "policies"
                       / "ensemble" / "manifest.json").read_text())
    assert held["profile"]["levers"] == {"min_control_steps": 3}
    doubled = json.loads((out / "ablations" / "sub_agent_episodes=1600" / "0" / "policies"
                          / "obstacle_avoidance" / "manifest.json").read_text())
    assert doubled["episodes"] == 4  # the override of 2, doubled as the lever doubles 800
    assert set(record["levers_chosen"]) == set(registry.LEVER_VALUES)
    assert record["levers_chosen"]["min_control_steps"] in (1, 3, 5)
    ablation = record["ablations"]["default with sees_proposals=False"]
    assert set(ablation["success_rate"]["by_seed"]) == {"0", "1"}
    manifest = json.loads((out / "ablations" / "sees_proposals" / "0" / "policies"
                           / "ensemble" / "manifest.json").read_text())
    assert manifest["sees_proposals"] is False
    assert manifest["profile"]["name"] == "default with sees_proposals=False"
    # a switch that bears on a sub-agent retrains it under the variant, the other is copied
    start = json.loads((out / "ablations" / "avoidance_start" / "0" / "policies"
                        / "obstacle_avoidance" / "manifest.json").read_text())
    assert start["profile"]["switches"]["avoidance_start"] == "region"
    copied = json.loads((out / "ablations" / "avoidance_start" / "0" / "policies"
                         / "goal_approaching" / "manifest.json").read_text())
    assert copied["profile"]["name"] == "default"
    switching = record["switching"]
    assert sum(switching["share_of_steps_by_agent"].values()) == pytest.approx(1.0)
    report = (out / "report.md").read_text()
    assert "## Across training seeds" in report and "this run" in report
    assert "### What each reading does to the ensemble (from the `default` profile)" in report
    assert "default with min_control_steps=5 (*lever*)" in report
    assert "Levers chosen by mean validation success (profile `default`" in report
    assert report.index("## Profile `default`") < report.index("## The shipped policies")
    assert "**Answer (profile `default`).** Across training seeds the ensemble is" in report
    assert "**Target** (ensemble >= 97% over seeds" in report
    assert (out / "success_vs_path_default.png").read_bytes()[:8] == PNG
    assert set(record["ensemble_against"]) == {"rank_voting", "linear_voting", "per_ddqn",
                                               "dueling_dqn"}
    assert {len(text) for methods in record["outcomes"].values()
            for text in methods.values()} == {2}  # each seed's outcome on each of 2 scenes
    assert set(record["ensemble_against"]["per_ddqn"]["scene_paired"]) == {
        "ensemble_only", "per_ddqn_only", "clustered", "crossed"}
    assert (out / "learning_curves.png").read_bytes()[:8] == PNG
    pieces = json.loads((out / "pieces.json").read_text())
    assert {f"train/{m}" for m in registry.TRAINABLE} <= set(pieces)  # each: both seeds
    assert {f"ablation/{switch}" for switch in variants} <= set(pieces)
    assert "ablation/sub_agent_episodes=1600" in pieces
    before = {name: pieces[name]["wall_s"] for name in pieces}
    assert cli.main(argv) == 0  # a rerun reuses every finished job
    again = json.loads((out / "pieces.json").read_text())
    assert {name: again[name]["wall_s"] for name in before} == before


def test_training_flags_need_train(tmp_path, capsys):
    assert cli.main(["reproduce", "--out", str(tmp_path / "r"), "--training-seeds", "2"]) == 2
    assert "--training-seeds needs --train" in capsys.readouterr().err


def test_the_reading_names_the_best_method_and_those_significantly_above_the_ensemble():
    from usv_mujoco.experiments.paper.report import _reading

    solved = {"ensemble": 80, "dueling_dqn": 100, "per_ddqn": 80, "astar_orca": 40,
              "linear_voting": 80, "rank_voting": 80}
    episodes = {m: [EpisodeResult(i, i < n, True, False, 16.0, 10.0, 1.0, 100)
                    for i in range(100)] for m, n in solved.items()}
    methods = {m: _metrics(success_rate=n / 100, success_rate_ci=(0.0, 1.0))
               for m, n in solved.items()}
    reading = _reading(_evaluation(methods), episodes)[0]
    assert "the most successful method is dueling_dqn (100.0%)" in reading
    assert "mean path 16.00 m" in reading
    assert "significantly below dueling_dqn, and significantly above astar_orca." in reading
    episodes["dueling_dqn"] = episodes["ensemble"]
    methods["dueling_dqn"] = methods["ensemble"]
    assert "No method is significantly above the ensemble" in _reading(
        _evaluation(methods), episodes)[0]


def _seed_policies(out, seed=0):
    """Seed ``seed``'s policies: copies of the shipped ones, all of the same seed and score."""
    target = seeds.seed_policies(out, seed)
    for method in registry.TRAINABLE:
        shutil.copytree(default_policies_dir() / method, target / method)
        path = target / method / "manifest.json"
        path.write_text(json.dumps({**json.loads(path.read_text()), "seed": seed,
                                    "episodes": 2, "validation_success": 0.5}))
    return target


def test_a_seeds_evaluation_is_redone_when_its_policies_are_swapped_or_damaged(tmp_path,
                                                                               monkeypatch):
    policies = _seed_policies(tmp_path)
    evaluated = []

    def fake_evaluate(methods, *, source, **kwargs):
        evaluated.append({m: json.loads((source.policies_dir / m / "manifest.json").read_text())[
            "method"] for m in reproduce.TRAINED_PAPER_METHODS if m in registry.TRAINABLE})
        return _evaluation({m: _metrics(success_rate=0.5) for m in methods}), {}

    monkeypatch.setattr(evaluation, "evaluate", fake_evaluate)
    config = reproduce.ReproduceConfig(out=tmp_path, episodes=2, train=True, progress=False)
    pieces = Pieces(tmp_path / "pieces.json")
    for _ in range(2):
        reproduce._evaluate_seed(config, pieces, 0)
    assert len(evaluated) == 1  # reused
    (policies / "per_ddqn").rename(tmp_path / "swap")
    (policies / "dueling_dqn").rename(policies / "per_ddqn")
    (tmp_path / "swap").rename(policies / "dueling_dqn")
    reproduce._evaluate_seed(config, pieces, 0)
    assert len(evaluated) == 2 and evaluated[1]["per_ddqn"] == "dueling_dqn"


def test_a_damaged_evaluation_is_named_and_redone(tmp_path, monkeypatch, capsys):
    _seed_policies(tmp_path)
    calls = []

    def fake_evaluate(methods, **kwargs):
        calls.append(methods)
        return _evaluation({m: _metrics(success_rate=0.5) for m in methods}), {}

    monkeypatch.setattr(evaluation, "evaluate", fake_evaluate)
    config = reproduce.ReproduceConfig(out=tmp_path, episodes=2, train=True, progress=False)
    reproduce._evaluate_seed(config, Pieces(tmp_path / "pieces.json"), 0)
    report = tmp_path / "seeds" / "0" / "evaluation_path_planning.json"
    report.write_text('{"methods": {')  # cut short
    result = reproduce._evaluate_seed(config, Pieces(tmp_path / "pieces.json"), 0)
    assert len(calls) == 2 and result.methods["ensemble"].success_rate == 0.5
    assert f"redoing piece 'evaluate_seed/0': its output {report} was changed" in \
        capsys.readouterr().err


@pytest.mark.parametrize("seed", ["../../evil", -1, 2**32, True, 1.0, None])
def test_a_shipped_manifests_seed_must_be_a_seed_before_it_becomes_a_path(tmp_path, seed):
    policies, first = tmp_path / "policies", next(iter(registry.TRAINABLE))
    (policies / first).mkdir(parents=True)
    (policies / first / "manifest.json").write_text(json.dumps({"seed": seed}))
    config = reproduce.ReproduceConfig(out=tmp_path, train=True, progress=False)
    with pytest.raises(ValueError, match=rf"policies/{first}/manifest.json: field 'seed' must "
                                         r"be an integer from 0 to 4294967295"):
        reproduce._learning_curves(config, policies)


def test_training_seeds_past_the_largest_seed_leave_no_output_directory(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["reproduce", "--out", str(out), "--train", "--seed", str(2**32 - 1),
            "--training-seeds", "2", "--quiet"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pass the largest seed 4294967295" in err
    assert not out.exists()


def _metrics(**values):
    """Metrics of one successful episode, with ``values`` in place of its own."""
    one = evaluation.summarise([EpisodeResult(0, True, True, False, 16.0, 10.0, 1.0, 100)])
    return dataclasses.replace(one, **values)


def _evaluation(methods):
    """An evaluation of the default profile with these metrics by method."""
    return Evaluation("path_planning", 0, 100, registry.PROFILES["default"].summary(), methods)


@pytest.mark.slow
def test_reproduce_under_the_paper_profile_evaluates_its_shipped_policies(tmp_path):
    out = tmp_path / "report"
    assert cli.main(["reproduce", "--profile", "paper", "--out", str(out), "--episodes", "3",
                     "--variant-episodes", "2", "--workers", "1", "--replays", "0",
                     "--quiet"]) == 0
    report = (out / "report.md").read_text()
    leads = re.findall(r"^## Profile `(\w+)`: the ensemble against each baseline", report, re.M)
    assert leads == ["default", "paper"]  # both profiles' shipped records
    assert "## The readings of the paper" in report and "| Observation sizes |" in report
    used = json.loads((out / "evaluation_path_planning.json").read_text())
    assert used["profile"]["name"] == "paper"
    # its policies were retrained after the recorded run: the report says which, and that the
    # record's across-seed figures are not theirs
    assert "ensemble seed 7 (0.59; the run's 0.91)" in report
