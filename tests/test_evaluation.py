"""Evaluation: Wilson intervals, worker-count independence, determinism, input errors."""

import json

import numpy as np
import pytest

from usv_mujoco import cli, suite
from usv_mujoco.experiments.methods.registry import load_policy, method
from usv_mujoco.experiments.runs.evaluation import evaluate, format_table, summarise
from usv_mujoco.experiments.runs.records import Evaluation
from usv_mujoco.experiments.runs.rollout import evaluation_seed
from usv_mujoco.experiments.statistics import mcnemar_exact, wilson_interval


def _single_env(name: str):
    """A single environment (`suite.load`) of the evaluation's path planning, for method
    ``name``."""
    mode = method(name).action_mode
    return suite.load("usv", "path_planning", task_kwargs={
        "random": 0, "terminate_on_collision": False,
        **({} if mode == "discrete" else {"action_mode": mode})})


def _single_episode(env, policy, seed: int, choose: bool = False, on_step=None):
    """An oracle apart from the episode engine: one episode of a single environment from the
    scene ``seed`` draws, observation by observation (``policy.choose`` with ``choose``);
    returns (flags, steps, choices). ``on_step(timestep)`` after the reset and each step."""
    env.task.random.seed(seed)
    policy.reset()
    if hasattr(policy, "seed_episode"):
        policy.seed_episode(seed)
    timestep, steps, choices = env.reset(), 0, []
    while True:
        if on_step is not None:
            on_step(timestep)
        if timestep.last():
            return env.task.flags, steps, choices
        if choose:
            action, choice = policy.choose(timestep.observation)
            choices.append(choice)
        else:
            action = policy.act(timestep.observation)
        timestep, steps = env.step(action), steps + 1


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


def test_results_do_not_depend_on_worker_count_or_batch_size(monkeypatch):
    from usv_mujoco.experiments.runs import evaluation

    one, _ = evaluate(["random", "astar_orca"], episodes=4, seed=5, workers=1)
    reference = json.dumps(one.to_json(), sort_keys=True)
    for workers, num_envs in ((2, 64), (1, 1), (2, 3)):
        monkeypatch.setattr(evaluation, "NUM_ENVS", num_envs)
        other, _ = evaluate(["random", "astar_orca"], episodes=4, seed=5, workers=workers)
        assert json.dumps(other.to_json(), sort_keys=True) == reference, (workers, num_envs)


def test_a_batched_evaluation_plays_the_episodes_a_single_environment_plays():
    _, results = evaluate(["random", "astar_orca"], episodes=3, seed=2, workers=1)
    for name in ("random", "astar_orca"):
        env = _single_env(name)
        for result in results[name]:
            flags, steps, _ = _single_episode(env, load_policy(name, seed=2),
                                              evaluation_seed(2, result.episode))
            assert (steps, flags.success, flags.collided, flags.goal_reached) == (
                result.steps, result.success, result.collided, result.goal_reached)
            assert flags.path_length_m == pytest.approx(result.path_length_m, abs=1e-9)
            assert flags.min_clearance_m == pytest.approx(result.min_clearance_m, abs=1e-9)


def test_same_seed_same_json_and_different_seed_differs(tmp_path):
    paths = [tmp_path / f"{i}.json" for i in range(3)]
    for path, seed in zip(paths, (3, 3, 4), strict=True):
        assert cli.main(["evaluate", "--methods", "random", "--episodes", "3", "--seed",
                         str(seed), "--workers", "1", "--json", str(path), "--quiet"]) == 0
    a, b, c = (json.loads(p.read_text()) for p in paths)
    assert a == b and a != c
    assert set(a) == {"task", "seed", "episodes", "profile", "methods"}
    metrics = a["methods"]["random"]
    for name in ("success_rate", "goal_rate", "avoidance_rate"):
        lo, hi = metrics[f"{name}_ci"]
        assert lo <= metrics[name] <= hi
    assert {"path_length_m", "time_to_goal_s", "min_clearance_m", "episodes"} <= set(metrics)
    assert Evaluation.from_json(a).to_json() == a  # the file reads back as the record it was


def test_every_episode_meets_the_same_scene_for_every_method():
    _, results = evaluate(["random", "astar_orca"], episodes=3, seed=1, workers=1)
    assert [r.episode for r in results["random"]] == [0, 1, 2]
    for i in range(3):
        starts = []
        for name in ("random", "astar_orca"):
            env = _single_env(name)
            first = []
            _single_episode(env, load_policy(name), evaluation_seed(1, i),
                            on_step=lambda ts, first=first: first.append(ts.observation))
            starts.append(first[0])
            assert env.task.traffic is not None
        for key in starts[0]:
            np.testing.assert_array_equal(starts[0][key], starts[1][key])


def test_mcnemar_exact_known_values():
    assert mcnemar_exact([1, 1, 1, 1, 1, 0], [0, 0, 0, 0, 0, 0]) == (5, 0, 0.0625)
    assert mcnemar_exact([1, 0, 1], [0, 1, 1]) == (1, 1, 1.0)
    b, c, p = mcnemar_exact([1] * 20 + [0] * 2, [0] * 20 + [1] * 2)
    assert (b, c) == (20, 2) and p == pytest.approx(0.000121, abs=2e-6)


def test_method_that_does_not_fit_the_task_is_refused():
    with pytest.raises(ValueError, match="tasks it runs on.*path_planning"):
        evaluate(["ensemble"], episodes=1, seed=0, task="goal_approaching", workers=1)
    with pytest.raises(ValueError, match="distinct"):
        evaluate(["random", "random"], episodes=1, seed=0, workers=1)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--methods", "ensemble,magic"], "unknown method 'magic'; valid methods"),
        (["--methods", "random", "--task", "swimming"], "unknown task 'swimming'; valid tasks"),
        (["--methods", "random", "--episodes", "0"], "--episodes must be from 1 to"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert cli.main(["evaluate", "--workers", "1", "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_summary_and_table():
    report, results = evaluate(["random"], episodes=2, seed=0, workers=1)
    summary = summarise(results["random"])
    assert summary.episodes == 2 and report.methods == {"random": summary}
    table = format_table(report)
    assert "random" in table and "success" in table


def test_path_length_is_given_over_goal_reaching_and_over_successful_episodes():
    """A goal reached after a collision counts in the first reading, not in the second."""
    from usv_mujoco.experiments.runs.records import EpisodeResult

    def episode(i, success, goal, collided, path):
        return EpisodeResult(episode=i, success=success, goal_reached=goal, collided=collided,
                             path_length_m=path, time_to_goal_s=10.0, min_clearance_m=1.0,
                             steps=100)

    summary = summarise([episode(0, True, True, False, 16.0),
                         episode(1, False, True, True, 20.0),
                         episode(2, False, False, True, 5.0)])
    assert summary.path_length_m == 18.0 and summary.path_length_successful_m == 16.0
    assert summary.path_length_successful_m_std is None
    assert summarise([episode(0, False, False, True, 5.0)]).path_length_successful_m is None


def test_paired_sign_flip_exact_p_values():
    from usv_mujoco.experiments.statistics import paired_sign_flip

    # all five differences positive: only the all-plus and all-minus patterns are as extreme
    assert paired_sign_flip([1, 2, 3, 4, 5], [0, 0, 0, 0, 0]) == pytest.approx(2 / 32)
    assert paired_sign_flip([1, 1], [1, 1]) == 1.0
    with pytest.raises(ValueError, match="equal, non-zero length"):
        paired_sign_flip([1, 2], [1])


def test_a_batch_records_the_ensembles_choices_as_a_single_environment_does():
    from usv_mujoco.experiments.runs.rollout import make_batch, run_episodes

    policy = load_policy("ensemble")
    seeds = [evaluation_seed(4, i) for i in range(3)]
    played = run_episodes(make_batch("path_planning", 2, terminate_on_collision=False), policy,
                          seeds, choices=True)
    env = _single_env("ensemble")
    for episode, seed in zip(played, seeds, strict=True):
        single_flags, single_steps, single_choices = _single_episode(env, policy, seed,
                                                                     choose=True)
        assert (episode.steps, list(episode.choices)) == (single_steps, single_choices)
        assert len(episode.choices) == episode.steps
        assert (episode.collision_step is not None) == single_flags.collided == \
            episode.flags.collided
