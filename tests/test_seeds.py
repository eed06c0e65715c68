"""Training over several seeds: job order, choosing by validation, statistics across seeds."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

import pytest

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.experiments.methods.registry import load_policy
from usv_mujoco.experiments.runs import seeds
from usv_mujoco.experiments.runs.pieces import Pieces
from usv_mujoco.experiments.runs.records import TrainedSeed, TrainJob


def test_waves_put_a_method_after_what_it_uses_and_long_budgets_first():
    waves = seeds.waves()
    assert [m for wave in waves for m in wave] != [] and sorted(
        m for wave in waves for m in wave) == sorted(registry.TRAINABLE)
    position = {m: i for i, wave in enumerate(waves) for m in wave}
    for method in registry.TRAINABLE:
        assert all(position[used] < position[method] for used in registry.METHODS[method].uses)
    first = [registry.METHODS[m].training.episodes for m in waves[0]]
    assert first == sorted(first, reverse=True)


def test_training_seeds_are_consecutive_and_checked():
    assert seeds.training_seeds(3, 2) == (3, 4)
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ValueError, match="integer >= 1"):
            seeds.training_seeds(0, bad)
    with pytest.raises(ValueError, match="largest seed"):
        seeds.training_seeds(2**32 - 1, 2)


def _fake_seed_runs(out, scores):
    """Each seed's policies: copies of the shipped ones (the sub-agents the shipped ensemble was
    trained with) with the given validation success."""
    shipped = default_policies_dir()
    for seed, by_method in scores.items():
        target = seeds.seed_policies(out, seed)
        for method in registry.TRAINABLE:
            source = (shipped / "ensemble" / "sub_agents" / method
                      if method in registry.SUB_AGENTS else shipped / method)
            shutil.copytree(source, target / method)
            path = target / method / "manifest.json"
            manifest = json.loads(path.read_text())
            manifest.update(seed=seed, validation_success=by_method.get(method, 0.5))
            path.write_text(json.dumps(manifest))


def test_each_method_ships_its_best_validated_seed_with_its_own_sub_agents(tmp_path):
    _fake_seed_runs(tmp_path, {
        0: {"obstacle_avoidance": 0.9, "ensemble": 0.95, "per_ddqn": 0.8},
        1: {"obstacle_avoidance": 0.97, "ensemble": 0.95, "per_ddqn": 0.9},
        2: {"obstacle_avoidance": 0.93, "ensemble": 0.94, "per_ddqn": 0.85},
    })
    selection = seeds.select_by_validation(tmp_path, (0, 1, 2))
    assert selection["obstacle_avoidance"].seed == 1
    assert selection["ensemble"].seed == 0  # a tie goes to the lowest seed
    assert selection["per_ddqn"].seed == 1
    shipped = tmp_path / "policies"
    ensemble = json.loads((shipped / "ensemble" / "manifest.json").read_text())
    assert ensemble["seed"] == 0 and ensemble["selection"]["validation_success"] == {
        "0": 0.95, "1": 0.95, "2": 0.94}
    for used in registry.SUB_AGENTS:  # the ensemble's own sub-agents: seed 0's
        nested = json.loads((shipped / "ensemble" / "sub_agents" / used
                             / "manifest.json").read_text())
        assert nested["seed"] == 0
    weights = (shipped / "ensemble" / "q_network.pt").read_bytes()
    assert ensemble["weights_sha256"] == hashlib.sha256(weights).hexdigest()
    assert load_policy("ensemble", shipped) is not None
    assert load_policy("linear_voting", shipped) is not None
    assert json.loads((shipped / "selection.json").read_text()) == {
        method: record.to_json() for method, record in selection.items()}


def test_across_seeds_summarises_each_methods_success():
    from usv_mujoco.experiments.runs.records import Evaluation

    per_seed = {s: Evaluation("path_planning", 0, 1, registry.PROFILES["default"].summary(),
                              {"ensemble": _metrics(success_rate=v)})
                for s, v in ((0, 0.9), (1, 0.94), (2, 0.98))}
    row = seeds.across_seeds(per_seed, ["ensemble"])["ensemble"]
    assert row.by_seed == {"0": 0.9, "1": 0.94, "2": 0.98}
    assert row.mean == pytest.approx(0.94) and row.std == pytest.approx(0.04)
    assert (row.min, row.max) == (0.9, 0.98)
    assert row.ci95[0] <= 0.94 <= row.ci95[1]


@pytest.mark.slow
def test_ray_and_the_local_pool_train_the_same_policies(tmp_path):
    pytest.importorskip("ray")
    results = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        seeds.train_seeds(out, (0, 1), Pieces(out / "pieces.json"),
                          seeds.Budget(episodes=2, validation_episodes=2),
                          seeds.Backend(backend, workers=2))
        results[backend] = {
            (seed, method): (seeds.seed_policies(out, seed) / method / "q_network.pt")
            .read_bytes() for seed in (0, 1) for method in registry.TRAINABLE}
    assert results["local"] == results["ray"]


def test_ablation_summary_has_no_path_where_no_seed_succeeded():
    from usv_mujoco.experiments.paper.ablations import summarise_seeds
    from usv_mujoco.experiments.statistics import SeedSummary

    row = _metrics(success_rate=0.0, goal_rate=0.0, avoidance_rate=1.0, path_length_m=None,
                   path_length_successful_m=None)
    summary = summarise_seeds({"1": row, "0": dataclasses.replace(
        row, success_rate=0.5, path_length_m=16.0, path_length_successful_m=16.0)})
    assert summary.seeds == ("0", "1")
    assert summary.success_rate.mean == 0.25
    assert summary.path_length_m == SeedSummary(by_seed={"1": None, "0": 16.0}, mean=16.0,
                                                std=None, min=16.0, max=16.0, ci95=None)
    assert summarise_seeds({"0": row}).path_length_m.mean is None


def _swap(a, b):
    a.rename(a.with_name("swap"))
    b.rename(a)
    a.with_name("swap").rename(b)


def test_training_pieces_whose_policies_were_swapped_are_redone(tmp_path, monkeypatch, capsys):
    trained = []

    def fake_train_job(method, training_seeds, out, *args):
        for seed in training_seeds:
            trained.append((seed, method))
            policies_dir = seeds.seed_policies(Path(out), seed)
            shutil.rmtree(policies_dir / method, ignore_errors=True)
            shutil.copytree(default_policies_dir() / method, policies_dir / method)
        return TrainJob({str(s): TrainedSeed(s, 2, 0.5, 1, 0.5, 0.0) for s in training_seeds},
                        0.0)

    monkeypatch.setattr(seeds, "train_job", fake_train_job)
    monkeypatch.setattr(seeds, "run_on", lambda backend, function, args, workers, address: [
        (a, function(*a)) for a in args])
    out = tmp_path / "out"

    def train() -> None:
        seeds.train_seeds(out, (0,), Pieces(out / "pieces.json"))

    train()
    assert sorted(trained) == sorted((0, m) for m in registry.TRAINABLE)
    trained.clear()
    train()
    assert trained == []  # everything reused
    policies = seeds.seed_policies(out, 0)
    _swap(policies / "per_ddqn", policies / "dueling_dqn")
    train()
    assert sorted(trained) == [(0, "dueling_dqn"), (0, "per_ddqn")]  # the jobs of both methods
    assert "was changed or replaced since it was made" in capsys.readouterr().err
    for method in ("per_ddqn", "dueling_dqn"):
        assert json.loads((policies / method / "manifest.json").read_text())["method"] == method


def test_the_voting_rules_ship_one_seeds_sub_agents_not_each_ones_best(tmp_path):
    """Obstacle avoidance validates best at seed 1, goal approaching at seed 0: voting over
    the pair of one seed (the best mean: seed 0), never over seed 1's and seed 0's."""
    _fake_seed_runs(tmp_path, {
        0: {"obstacle_avoidance": 0.9, "goal_approaching": 1.0},
        1: {"obstacle_avoidance": 0.95, "goal_approaching": 0.8},
    })
    selection = seeds.select_by_validation(tmp_path, (0, 1))
    assert (selection["obstacle_avoidance"].seed, selection["goal_approaching"].seed) == (1, 0)
    for method in ("linear_voting", "rank_voting"):
        assert selection[method].seed == 0
        assert selection[method].validation_success == {"0": 0.95, "1": 0.875}
        shipped = tmp_path / "policies" / method
        for used in registry.METHODS[method].uses:
            kept = json.loads((shipped / "sub_agents" / used / "manifest.json").read_text())
            assert kept["seed"] == 0
        policy = registry.load_policy(method, tmp_path / "policies")
        assert len(policy.sub_agents) == 2


def test_shipping_refuses_links_in_a_seeds_policies(tmp_path):
    _fake_seed_runs(tmp_path, {0: {}})
    source = seeds.seed_policies(tmp_path, 0)
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "secret.txt").write_text("not a policy's")
    (source / "per_ddqn" / "notes.txt").symlink_to(tmp_path / "outside" / "secret.txt")
    with pytest.raises(ValueError, match=r"cannot copy .*per_ddqn: .*notes.txt is a symbolic "
                                         r"link; only regular files and directories"):
        seeds.select_by_validation(tmp_path, (0,))
    assert not (tmp_path / "policies" / "per_ddqn").exists()
    (source / "per_ddqn" / "notes.txt").unlink()
    shutil.rmtree(source / "obstacle_avoidance")
    (source / "obstacle_avoidance").symlink_to(default_policies_dir() / "obstacle_avoidance")
    with pytest.raises(ValueError, match=r"obstacle_avoidance: it is a symbolic link, not a "
                                         r"directory"):
        seeds.select_by_validation(tmp_path, (0,))


@pytest.mark.parametrize("value", ["high", None, True, 1.5])
def test_a_seeds_validation_success_of_the_wrong_shape_names_file_and_field(tmp_path, value):
    _fake_seed_runs(tmp_path, {0: {}, 1: {"per_ddqn": value}})
    with pytest.raises(ValueError, match=r"seeds/1/policies/per_ddqn/manifest.json: field "
                                         r"'validation_success' must be a number from 0 to 1"):
        seeds.select_by_validation(tmp_path, (0, 1))


def test_an_ablation_trains_on_its_seeds_current_sub_agents(tmp_path, monkeypatch):
    from usv_mujoco.experiments.paper import ablations

    seen = []

    def fake_train_into(method, runs, setup):
        (run,) = runs
        seen.append({used: json.loads((run.policies_dir / used / "manifest.json").read_text())[
            "episodes"] for used in registry.METHODS["ensemble"].uses})
        return [{"seed": run.seed, "validation_success": 0.5, "wall_time_s": 0.0,
                 "session_wall_time_s": 0.0}]

    monkeypatch.setattr(ablations, "train_into", fake_train_into)
    for episodes in (11, 22):  # the seed's sub-agents are retrained with another budget
        _fake_seed_runs(tmp_path / str(episodes), {0: {}})
        shutil.rmtree(seeds.seed_policies(tmp_path, 0), ignore_errors=True)
        shutil.copytree(seeds.seed_policies(tmp_path / str(episodes), 0),
                        seeds.seed_policies(tmp_path, 0))
        for used in registry.METHODS["ensemble"].uses:
            path = seeds.seed_policies(tmp_path, 0) / used / "manifest.json"
            path.write_text(json.dumps({**json.loads(path.read_text()), "episodes": episodes}))
        ablations.ablation_job(registry.PROFILES["default"], "sees_proposals", (0,),
                               str(tmp_path), episodes, None, "")
    assert seen == [dict.fromkeys(registry.METHODS["ensemble"].uses, n) for n in (11, 22)]


def _metrics(**values):
    """Metrics of one successful episode, with ``values`` in place of its own."""
    from usv_mujoco.experiments.runs.evaluation import summarise
    from usv_mujoco.experiments.runs.records import EpisodeResult

    one = summarise([EpisodeResult(0, True, True, False, 16.0, 10.0, 1.0, 100)])
    return dataclasses.replace(one, **values)
