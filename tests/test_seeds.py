"""Training over several seeds: job order, choosing by validation, statistics across seeds."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest

from usv_mujoco.experiments import registry, seeds
from usv_mujoco.experiments.loaders import default_policies_dir
from usv_mujoco.experiments.pieces import Pieces
from usv_mujoco.experiments.registry import load_policy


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
    """Each seed's policies: copies of the shipped ones with the given validation success."""
    for seed, by_method in scores.items():
        target = seeds.seed_policies(out, seed)
        for method in registry.TRAINABLE:
            shutil.copytree(default_policies_dir() / method, target / method)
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
    assert selection["obstacle_avoidance"]["seed"] == 1
    assert selection["ensemble"]["seed"] == 0  # a tie goes to the lowest seed
    assert selection["per_ddqn"]["seed"] == 1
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
    assert json.loads((shipped / "selection.json").read_text()) == selection


def test_across_seeds_summarises_each_methods_success():
    per_seed = {s: {"methods": {"ensemble": {"success_rate": v}}}
                for s, v in ((0, 0.9), (1, 0.94), (2, 0.98))}
    row = seeds.across_seeds(per_seed, ["ensemble"])["ensemble"]
    assert row["by_seed"] == {"0": 0.9, "1": 0.94, "2": 0.98}
    assert row["mean"] == pytest.approx(0.94) and row["std"] == pytest.approx(0.04)
    assert (row["min"], row["max"]) == (0.9, 0.98)
    assert row["ci95"][0] <= 0.94 <= row["ci95"][1]


@pytest.mark.slow
def test_ray_and_the_local_pool_train_the_same_policies(tmp_path):
    pytest.importorskip("ray")
    results = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        seeds.train_seeds(out, (0, 1), Pieces(out / "pieces.json"), backend=backend,
                          workers=2, episodes=2, validation_episodes=2)
        results[backend] = {
            (seed, method): (seeds.seed_policies(out, seed) / method / "q_network.pt")
            .read_bytes() for seed in (0, 1) for method in registry.TRAINABLE}
    assert results["local"] == results["ray"]


def test_ablation_summary_has_no_path_where_no_seed_succeeded():
    from usv_mujoco.experiments.ablations import summarise_seeds

    row = {"success_rate": 0.0, "goal_rate": 0.0, "avoidance_rate": 1.0, "path_length_m": None}
    summary = summarise_seeds({"1": row, "0": {**row, "success_rate": 0.5,
                                               "path_length_m": 16.0}})
    assert summary["seeds"] == ["0", "1"]
    assert summary["success_rate"]["mean"] == 0.25
    assert summary["path_length_m"] == {"mean": 16.0, "std": None,
                                        "by_seed": {"1": None, "0": 16.0}}
    assert summarise_seeds({"0": row})["path_length_m"]["mean"] is None
