"""usv_mujoco.experiments.baselines: the plan, the search's choice, the records' tables (the
shipped ones regenerated), the optional extra, and a tiny run that resumes and reproduces a
cell to the bit."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from usv_mujoco import cli
from usv_mujoco.experiments.baselines import job, plan, tables

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "assets" / "baselines"


def _generate():
    spec = importlib.util.spec_from_file_location("docs_generate", ROOT / "docs" / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_plan_refuses_what_it_cannot_run():
    with pytest.raises(ValueError, match=r"budgets must name every training task"):
        plan.Plan(budgets={"path_planning": 1000})
    with pytest.raises(ValueError, match=r"integer >= num_envs x checkpoints \(160\)"):
        plan.Plan(budgets=dict.fromkeys(plan.TASKS, 100))
    with pytest.raises(ValueError, match=r"\{'search_steps': 100\}"):
        plan.Plan(search_steps=100)
    with pytest.raises(ValueError, match=r"exclude the search's seed 100"):
        plan.Plan(seeds=(0, plan.SEARCH_SEED))
    with pytest.raises(ValueError, match=r"unknown algorithm 'sac'; valid: \['ppo'"):
        plan.check_algorithm("sac")


def test_every_learner_searches_the_same_three_learning_rates_around_its_base():
    for algorithm in plan.ALGORITHMS:
        found = plan.candidates(algorithm)
        base = plan.BASE_HYPERPARAMETERS[algorithm]["learning_rate"]
        assert list(found) == ["lr x0.3", "lr x1", "lr x3"]
        assert [c["learning_rate"] for c in found.values()] == pytest.approx(
            [0.3 * base, base, 3 * base])
    assert {name for j in job.search_jobs(plan.Plan()) for name in [j.name]} == {
        job.search_name(a, c) for a in plan.ALGORITHMS for c in plan.candidates(a)}
    assert all(j.variants == () and j.cell["task"] == plan.SEARCH_TASK
               and j.cell["seed"] == plan.SEARCH_SEED and j.cell["steps"] == 100_000
               for j in job.search_jobs(plan.Plan()))


def _curve(*values):
    return {"validation_episodes": 100,
            "curve": [{"env_steps": i, "validation_success": v} for i, v in enumerate(values)]}


def test_the_search_chooses_by_the_last_three_checks_and_ties_go_to_the_base():
    records = {}
    for algorithm in plan.ALGORITHMS:
        records[job.search_name(algorithm, "lr x0.3")] = _curve(0.9, 0.09, 0.09, 0.09)
        records[job.search_name(algorithm, "lr x1")] = _curve(0.0, 0.08, 0.15, 0.04)
        records[job.search_name(algorithm, "lr x3")] = _curve(0.5, 0.1, 0.1, 0.05)
    records[job.search_name("a2c", "lr x3")] = _curve(0.0, 0.6, 0.6, 0.6)
    chosen = job.choose(records)
    assert chosen["ppo"]["candidate"] == "lr x1"  # 27 successes tie with 27: the base wins
    assert chosen["ppo"]["scores"] == {"lr x0.3": 27, "lr x1": 27, "lr x3": 25}
    assert chosen["a2c"]["candidate"] == "lr x3"
    assert chosen["a2c"]["hyperparameters"]["learning_rate"] == pytest.approx(2.1e-3)


def test_the_learners_module_without_sb3_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    monkeypatch.delitem(sys.modules, "usv_mujoco.experiments.baselines.learners",
                        raising=False)
    with pytest.raises(ImportError, match=r"pip install usv-mujoco\[sb3\]"):
        importlib.import_module("usv_mujoco.experiments.baselines.learners")


def test_the_shipped_records_hold_every_cell_over_five_seeds():
    records = job.read_records(SHIPPED)
    cells = {(r["task"], r["algorithm"]): set() for r in records}
    for r in records:
        cells[(r["task"], r["algorithm"])].add(r["seed"])
        assert set(r["evaluation"]["metrics"]) == set(plan.VARIANTS[r["task"]])
        assert set(r["best_validated"]["metrics"]) == set(plan.VARIANTS[r["task"]])
        assert r["steps"] == plan.Plan().budgets[r["task"]]
        assert r["evaluation"]["episodes"] == 1000 and r["evaluation"]["seed"] == 0
        assert r["versions"]["stable_baselines3"] and r["wall_s"]["train"] > 0
        assert r["curve"][-1]["env_steps"] == r["env_steps"]
    assert cells == {(t, a): set(plan.Plan().seeds) for t in plan.TASKS
                     for a in plan.ALGORITHMS}


def test_the_tables_are_regenerated_from_the_shipped_records():
    records = job.read_records(SHIPPED)
    for task in plan.TASKS:
        for row in tables.rows(records, task):
            label, variant = row[0], row[1].strip("`")
            algorithm = next(a for a, name in plan.LABELS.items() if name == label)
            rates = [r["evaluation"]["metrics"][variant]["success_rate"] for r in records
                     if r["task"] == task and r["algorithm"] == algorithm]
            assert row[3].split(" ")[0] == f"{100 * np.mean(rates):.1f}"
    generate = _generate()
    page = (ROOT / "docs" / "paper" / "results.md").read_text()
    blocks = generate._blocks()
    assert generate.found(page)["baselines-tables"] == blocks["baselines-tables"]().rstrip(
        "\n") + "\n"
    readme = (ROOT / "README.md").read_text()
    assert generate.found(readme)["baselines-headline"] == blocks["baselines-headline"]() + "\n"


@pytest.mark.slow
def test_a_tiny_run_resumes_and_its_cell_reproduces_to_the_bit(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["baselines", "run", "--out", str(out), "--steps", "320", "--seeds", "0",
            "--checkpoints", "2", "--validation-episodes", "4", "--episodes", "4",
            "--no-search"]
    assert cli.main(argv) == 0
    assert "done in" in capsys.readouterr().err
    assert len(job.read_records(out)) == len(plan.TASKS) * len(plan.ALGORITHMS)
    assert cli.main(argv) == 0  # every piece reused
    assert "done in" not in capsys.readouterr().err
    for algorithm in ("ppo", "cleanrl_dqn"):
        assert cli.main(["baselines", "cell", "--task", "goal_approaching", "--algorithm",
                         algorithm, "--seed", "0", "--records", str(out)]) == 0
        assert "equal to the record to the bit" in capsys.readouterr().out
    assert cli.main(["baselines", "tables", "--records", str(out), "--out",
                     str(tmp_path / "t")]) == 0
    assert (tmp_path / "t" / "learning_curves_path_planning.png").stat().st_size > 0
    assert "| SB3 A2C | `path_planning_noisy` | 1 |" in (tmp_path / "t" / "tables.md").read_text()
