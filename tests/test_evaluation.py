"""Evaluation: Wilson intervals, worker-count independence, determinism, input errors."""

import json

import pytest

from usv_mujoco import cli
from usv_mujoco.evaluation import evaluate, format_table, summarise, wilson_interval


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [(8, 10, 0.4902, 0.9433), (0, 10, 0.0, 0.2775), (93, 100, 0.8626, 0.9657),
     (50, 50, 0.9287, 1.0)],
)
def test_wilson_interval_known_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


def test_wilson_interval_rejects_nonsense():
    with pytest.raises(ValueError, match="n=0"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)


def test_results_do_not_depend_on_worker_count():
    one, _ = evaluate(["random", "astar_orca"], episodes=4, seed=5, workers=1)
    two, _ = evaluate(["random", "astar_orca"], episodes=4, seed=5, workers=2)
    assert json.dumps(one, sort_keys=True) == json.dumps(two, sort_keys=True)


def test_same_seed_same_json_and_different_seed_differs(tmp_path):
    paths = [tmp_path / f"{i}.json" for i in range(3)]
    for path, seed in zip(paths, (3, 3, 4), strict=True):
        assert cli.main(["evaluate", "--methods", "random", "--episodes", "3", "--seed",
                         str(seed), "--workers", "1", "--json", str(path), "--quiet"]) == 0
    a, b, c = (json.loads(p.read_text()) for p in paths)
    assert a == b and a != c
    assert set(a) == {"task", "seed", "episodes", "methods"}
    metrics = a["methods"]["random"]
    for name in ("success_rate", "goal_rate", "avoidance_rate"):
        lo, hi = metrics[f"{name}_ci"]
        assert lo <= metrics[name] <= hi
    assert {"path_length_m", "time_to_goal_s", "min_clearance_m", "episodes"} <= set(metrics)


def test_every_episode_meets_the_same_scene_for_every_method():
    _, results = evaluate(["random", "astar_orca"], episodes=3, seed=1, workers=1)
    assert [r.episode for r in results["random"]] == [0, 1, 2]
    assert [r.episode for r in results["astar_orca"]] == [0, 1, 2]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--methods", "ensemble,magic"], "unknown method 'magic'; valid methods"),
        (["--methods", "random", "--task", "swimming"], "unknown task 'swimming'; valid tasks"),
        (["--methods", "random", "--episodes", "0"], "episodes must be >= 1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert cli.main(["evaluate", "--workers", "1", "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_summary_and_table():
    _, results = evaluate(["random"], episodes=2, seed=0, workers=1)
    summary = summarise(results["random"])
    assert summary["episodes"] == 2
    table = format_table({"task": "path_planning", "seed": 0, "episodes": 2,
                          "methods": {"random": summary}})
    assert "random" in table and "success" in table
