"""The batched suite: environment i of a batch is the single environment seeded seeds[i]."""

from __future__ import annotations

import math
import re

import dm_env
import numpy as np
import pytest
from dm_control.rl import control

from usv_mujoco import VesselParams, suite
from usv_mujoco.suite import constants
from usv_mujoco.suite.task import COURSES, check_courses

TASKS = [task for _, task in suite.ALL_TASKS]
TOLERANCE = 1e-9


def _singles(task, seeds, **kwargs):
    return [suite.load("usv", task, task_kwargs={"random": s, **kwargs}) for s in seeds]


def _assert_entry_matches(batch_step, i, single_step):
    assert batch_step.step_type[i] == int(single_step.step_type)
    if single_step.first():
        assert batch_step.reward[i] == 0.0 and batch_step.discount[i] == 1.0
    else:
        assert abs(batch_step.reward[i] - single_step.reward) <= TOLERANCE
        assert batch_step.discount[i] == single_step.discount
    for key, value in single_step.observation.items():
        np.testing.assert_allclose(batch_step.observation[key][i], value, rtol=0,
                                   atol=TOLERANCE, err_msg=key)


def _run_side_by_side(task, seeds, steps, action_seed=0, threads=None, **kwargs):
    """Steps a batch (on ``threads``) and its single environments with the same random
    actions; returns the number of episode ends seen in each environment."""
    batch = suite.load_batch("usv", task, len(seeds), seeds=seeds, task_kwargs=kwargs,
                             threads=threads)
    singles = _singles(task, seeds, **kwargs)
    first = batch.reset()
    for i, env in enumerate(singles):
        _assert_entry_matches(first, i, env.reset())
    rng = np.random.default_rng(action_seed)
    ends = np.zeros(len(seeds), dtype=int)
    end_steps = [set() for _ in seeds]
    counts = np.zeros(len(seeds), dtype=int)
    for _ in range(steps):
        actions = rng.integers(0, 5, len(seeds))
        step = batch.step(actions)
        for i, env in enumerate(singles):
            single = env.step(int(actions[i]))
            _assert_entry_matches(step, i, single)
            counts[i] += 1
            if single.last():
                ends[i] += 1
                end_steps[i].add(int(counts[i]))
                counts[i] = -1  # the next step is the new episode's FIRST
    return ends, end_steps


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize(("num_envs", "threads"), [(1, 1), (3, 1), (3, 2), (3, 3)])
def test_every_task_matches_its_single_environments_across_episode_ends(task, num_envs,
                                                                          threads):
    seeds = [11 * i + 5 for i in range(num_envs)]
    ends, _ = _run_side_by_side(task, seeds, steps=120, threads=threads, time_limit=8.0)
    assert (ends >= 2).all()  # several episodes each, ended by the limit or by the scene


@pytest.mark.parametrize("task", TASKS)
def test_sixteen_environments_end_their_episodes_at_different_steps(task):
    seeds = list(range(100, 116))
    ends, end_steps = _run_side_by_side(task, seeds, steps=150, action_seed=3, time_limit=24.0)
    assert (ends >= 1).all()
    distinct = set().union(*end_steps)
    assert len(distinct) >= 4  # episodes end at many different steps


def test_the_time_limit_truncates_with_discount_one_as_dm_control():
    seeds, kwargs = [0, 1], {"time_limit": 30.0}
    batch = suite.load_batch("usv", "goal_approaching", 2, seeds=seeds, task_kwargs=kwargs)
    singles = _singles("goal_approaching", seeds, **kwargs)
    batch.reset()
    for env in singles:
        env.reset()
    for k in range(150):  # east and west in turns: neither goal nor edge within 30 s
        action = 0 if (k // 3) % 2 == 0 else 4
        step = batch.step(np.array([action, action]))
        for i, env in enumerate(singles):
            _assert_entry_matches(step, i, env.step(action))
    assert (step.step_type == int(dm_env.StepType.LAST)).all()
    assert (step.discount == 1.0).all()


def test_an_ended_environment_restarts_on_the_next_step_and_ignores_that_action():
    batch = suite.load_batch("usv", "obstacle_avoidance", 2, seeds=[4, 5],
                             task_kwargs={"time_limit": 1.0})
    batch.reset()
    for _ in range(5):
        step = batch.step(np.array([2, 2]))
    assert (step.step_type == int(dm_env.StepType.LAST)).all()
    assert (step.discount == 1.0).all()  # the time limit truncates
    restarted = batch.step(np.array([0, 4]))
    assert (restarted.step_type == int(dm_env.StepType.FIRST)).all()
    assert (restarted.reward == 0.0).all() and (restarted.discount == 1.0).all()
    fresh = suite.load_batch("usv", "obstacle_avoidance", 2, seeds=[4, 5],
                             task_kwargs={"time_limit": 1.0})
    fresh.reset()
    for _ in range(5):
        fresh.step(np.array([2, 2]))
    again = fresh.step(np.array([3, 1]))  # other actions, same restart
    for key in restarted.observation:
        np.testing.assert_array_equal(restarted.observation[key], again.observation[key])


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.array([0, 1]), r"shape \(3,\)"),
        (np.array([[0, 1, 2]]), r"shape \(3,\)"),
        (np.array([0, 5, 1]), r"valid actions: 0\.\.4"),
        (np.array([-1, 0, 1]), r"valid actions: 0\.\.4"),
        (np.array([0.0, 1.0, 2.0]), r"integers in \[0, 5\)"),
        (np.array([True, False, True]), r"integers in \[0, 5\)"),
        ([0, 1, "2"], r"integers in \[0, 5\)"),
    ],
)
def test_bad_actions_are_refused_and_change_nothing(actions, message):
    batch = suite.load_batch("usv", "path_planning", 3, seeds=[1, 2, 3])
    reference = suite.load_batch("usv", "path_planning", 3, seeds=[1, 2, 3])
    batch.reset()
    reference.reset()
    batch.step(np.array([2, 1, 3]))
    reference.step(np.array([2, 1, 3]))
    with pytest.raises(ValueError, match=message):
        batch.step(actions)
    for _ in range(3):
        got, expected = batch.step(np.array([2, 2, 0])), reference.step(np.array([2, 2, 0]))
        np.testing.assert_array_equal(got.reward, expected.reward)
        for key in got.observation:
            np.testing.assert_array_equal(got.observation[key], expected.observation[key])


@pytest.mark.parametrize("count", [1, 3, 16, 17, 40])
def test_actions_out_of_range_are_named_for_few_and_many(count):
    actions = np.arange(count) % 5
    np.testing.assert_array_equal(check_courses(actions, "discrete", count), COURSES[actions])
    for bad in (5, -1):
        actions[count // 2] = bad
        message = rf"actions \[{bad}\] out of range; valid actions: 0..4"
        with pytest.raises(ValueError, match=message):
            check_courses(actions, "discrete", count)


def test_advance_is_step_without_the_observation():
    stepped = suite.load_batch("usv", "path_planning", 3, seeds=[4, 5, 6])
    advanced = suite.load_batch("usv", "path_planning", 3, seeds=[4, 5, 6])
    stepped.reset()
    advanced.reset()
    rng, seen = np.random.default_rng(3), set()
    for _ in range(300):
        actions = rng.integers(0, 5, 3)
        step = stepped.step(actions)
        seen |= set(step.step_type.tolist())
        step_type, reward, discount = advanced.advance(actions)
        np.testing.assert_array_equal(step_type, step.step_type)
        np.testing.assert_array_equal(reward, step.reward)
        np.testing.assert_array_equal(discount, step.discount)
        for key, value in advanced.core.observation().items():
            np.testing.assert_array_equal(value, step.observation[key])
    assert seen == {int(t) for t in dm_env.StepType}  # episodes ended and began anew


def test_bad_course_actions_are_refused():
    batch = suite.load_batch("usv", "path_planning", 2, seeds=0,
                             task_kwargs={"action_mode": "course"})
    batch.reset()
    for bad in (np.array([0.0, 4.0]), np.array([np.nan, 0.0]), np.array(["a", "b"])):
        with pytest.raises(ValueError, match=r"\[-pi, pi\]"):
            batch.step(bad)
    batch.step(np.array([1.5, -1.5]))


def test_course_mode_matches_the_single_environment():
    seeds = [8, 9]
    batch = suite.load_batch("usv", "path_planning", 2, seeds=seeds,
                             task_kwargs={"action_mode": "course"})
    singles = _singles("path_planning", seeds, action_mode="course")
    batch.reset()
    for env in singles:
        env.reset()
    courses = np.linspace(-3.0, 3.0, 40)
    for k in range(40):
        actions = np.array([courses[k], courses[-k - 1]])
        step = batch.step(actions)
        for i, env in enumerate(singles):
            _assert_entry_matches(step, i, env.step(actions[i]))


def test_stepping_a_subset_leaves_the_others_exactly_as_they_were():
    seeds = [21, 22, 23]
    batch = suite.load_batch("usv", "path_planning_noisy", 3, seeds=seeds)
    singles = _singles("path_planning_noisy", seeds)
    batch.reset()
    for env in singles:
        env.reset()
    rng = np.random.default_rng(7)
    for k in range(60):
        ids = np.array([0, 2]) if k % 3 else np.array([1])
        actions = rng.integers(0, 5, len(ids))
        frozen = [i for i in range(3) if i not in ids]
        before = {key: v[frozen].copy() for key, v in batch.core.observation().items()}
        step = batch.step(actions, env_ids=ids)
        for row, i in enumerate(ids):
            _assert_entry_matches(step, row, singles[i].step(int(actions[row])))
        for key, value in batch.core.observation().items():
            np.testing.assert_array_equal(value[frozen], before[key])


def test_specs_are_the_single_environments():
    batch = suite.load_batch("usv", "path_planning", 2)
    single = suite.load("usv", "path_planning")
    assert batch.action_spec() == single.action_spec()
    assert batch.observation_spec() == single.observation_spec()
    step = batch.reset()
    for key, spec in single.observation_spec().items():
        assert step.observation[key].shape == (2, *spec.shape)


def test_flags_are_kept_until_the_restart():
    batch = suite.load_batch("usv", "goal_approaching", 1, seeds=[3],
                             task_kwargs={"time_limit": 2.0})
    single = suite.load("usv", "goal_approaching", task_kwargs={"random": 3, "time_limit": 2.0})
    batch.reset()
    single.reset()
    for _ in range(10):
        batch.step(np.array([2]))
        single.step(2)
    assert batch.flags(0).steps == 10 == single.task.flags.steps
    assert batch.flags(0).path_length_m == pytest.approx(single.task.flags.path_length_m,
                                                         abs=1e-9)
    batch.step(np.array([2]))
    assert batch.flags(0).steps == 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_envs": 0}, r"num_envs must be an integer in \[1, 65536\]"),
        ({"num_envs": 10**7}, r"num_envs must be an integer in \[1, 65536\], got 10000000"),
        ({"num_envs": 2, "seeds": True}, "seeds must be None, an integer, or a list"),
        ({"num_envs": 2, "seeds": {1: 0, 2: 0}}, "got dict"),
        ({"num_envs": 2, "seeds": {1, 2}}, "got set"),
        ({"num_envs": 2, "seeds": [True, 1]}, r"seeds\[0\] must be an integer from 0 .*, got True"),
        ({"num_envs": 2, "seeds": [1]}, "num_envs=2"),
        ({"num_envs": 2, "seeds": [1, -1]}, r"seeds\[1\] must be an integer from 0 .*, got -1"),
        ({"num_envs": 1, "task_kwargs": {"random": 1}}, "valid task_kwargs for a batch"),
        ({"num_envs": 1, "task_kwargs": {"time_limit": 0}}, "time_limit"),
    ],
)
def test_bad_batch_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        suite.load_batch("usv", "path_planning", **kwargs)


def test_an_integer_seed_seeds_consecutive_environments():
    a = suite.load_batch("usv", "path_planning", 3, seeds=40).reset()
    b = suite.load_batch("usv", "path_planning", 3, seeds=[40, 41, 42]).reset()
    for key in a.observation:
        np.testing.assert_array_equal(a.observation[key], b.observation[key])


@pytest.mark.parametrize("task_kwargs", [
    {"vessel": VesselParams.preset("paper").replace({"yaw_inertia": 1e308})},
    {"vessel": VesselParams.preset("paper").replace({"added_mass.sway": 1e300})},
    {"current": (1e300, 0.0)},
])
def test_a_blow_up_raises_naming_the_environment_as_the_single_env_does(task_kwargs):
    batch = suite.load_batch("usv", "path_planning", 3, seeds=0, task_kwargs=task_kwargs)
    single = suite.load("usv", "path_planning", task_kwargs={"random": 0, **task_kwargs})
    batch.reset()
    single.reset()
    with pytest.raises(control.PhysicsError, match=r"physics of environment 0 became invalid"):
        single.step(2)
    with pytest.raises(control.PhysicsError, match=r"physics of environment 0 became invalid"):
        batch.step(np.array([2, 2, 2]))


BAD_SEEDS = [-1, 2**32, 2**70, np.int64(-1), np.uint64(2**32), 1.5, 3.0, True, np.bool_(True),
             "3", None]
"""Values no seed may be: negative, past `SEED_MAX`, not integers, booleans."""


@pytest.mark.parametrize("bad", BAD_SEEDS, ids=repr)
def test_every_caller_refuses_the_same_bad_seeds_with_one_message(bad):
    from usv_mujoco.experiments.runs import evaluation, rollout
    from usv_mujoco.suite.batch import SEED_MAX, check_seed, check_seeds

    def message(name):
        return (rf"^{re.escape(name)} must be an integer from 0 to {SEED_MAX} \(2\*\*32 - 1\), "
                rf"got {re.escape(repr(bad))}$")

    assert rollout.check_seed is check_seed
    for refuse, name in ((lambda: check_seed(bad), "seed"),
                         (lambda: check_seed(bad, "--seed"), "--seed"),
                         (lambda: check_seeds([0, bad], 2), "seeds[1]"),
                         (lambda: suite.load_batch("usv", "path_planning", 2, seeds=[bad, 0]),
                          "seeds[0]"),
                         (lambda: evaluation.evaluate(["random"], episodes=1, seed=bad), "seed")):
        with pytest.raises(ValueError, match=message(name)):
            refuse()


def test_the_seed_rule_takes_every_integer_type_up_to_seed_max():
    from usv_mujoco.suite.batch import SEED_MAX, check_seed, check_seeds, is_seed

    for good in (0, 7, SEED_MAX, np.int64(7), np.uint32(SEED_MAX)):
        assert type(check_seed(good)) is int and check_seed(good) == good
    assert check_seeds(SEED_MAX - 1, 2) == [SEED_MAX - 1, SEED_MAX]
    with pytest.raises(ValueError, match=r"^seeds\[2\] must be an integer from 0"):
        check_seeds(SEED_MAX - 1, 3)  # s, s + 1, s + 2: the last is past the rule
    # Gymnasium's rule, the vector env's adapter over this one: no upper bound.
    assert is_seed(2**70, high=None) and not is_seed(2**70)
    assert [is_seed(s, high=None) for s in BAD_SEEDS] == [
        False, True, True, False, True, False, False, False, False, False, False]


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("task_kwargs", [{}, {"max_random_current": 0.3}])
def test_restarts_draw_each_scene_as_its_uniform_calls_in_the_documented_order(task,
                                                                               task_kwargs):
    """`SceneDraws.draw` scales one random_sample per episode: the same bits, and the random
    state left where, one `uniform` call per number, a single environment's draws leave it."""
    core = suite.load_batch("usv", task, 1, seeds=0, task_kwargs=task_kwargs).core
    spec, half = core.spec, 0.5 * constants.OBSTACLE_SQUARE_SIDE_M
    drawn = core.scenes.draw([np.random.RandomState(s) for s in range(5)])
    for s in range(5):
        random = np.random.RandomState(s)
        x = random.uniform(*spec.start_x_m)
        y = (spec.start_y_m if isinstance(spec.start_y_m, float)
             else random.uniform(*spec.start_y_m))
        goal = ((random.uniform(*constants.GOAL_CENTRE_X_M), constants.GOAL_CENTRE_Y_M)
                if spec.has_goal else (0.0, 100.0))
        if spec.has_obstacles:
            starts = (np.asarray(constants.OBSTACLE_START_CENTRES_M)
                      + random.uniform(-half, half, (3, 2)))
            ends = (np.asarray(constants.OBSTACLE_END_CENTRES_M)
                    + random.uniform(-half, half, (3, 2)))
        else:
            starts = ends = np.asarray(constants.OBSTACLE_PARKING_M)
        water = core.scenes.fixed_current or (0.0, 0.0)
        if core.scenes.max_random_current > 0:
            speed = random.uniform(0.0, core.scenes.max_random_current)
            angle = random.uniform(-math.pi, math.pi)
            water = (speed * math.cos(angle), speed * math.sin(angle))
        for got, want in zip(drawn, (x, y, goal, starts, ends, water), strict=True):
            assert got[s].tobytes() == np.asarray(want, float).tobytes()
        after = np.random.RandomState(s)
        core.scenes.draw([after])
        assert after.random_sample() == random.random_sample()
