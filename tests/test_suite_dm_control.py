"""The suite the dm_control way: environment_kwargs, visualize_reward, the benchmarking tag,
copies of environments and batches, and what loading imports."""

from __future__ import annotations

import copy
import math
import os
import pickle
import re
import subprocess
import sys

import dm_env
import numpy as np
import pytest
from dm_control.rl import control
from without_scipy import WITHOUT_SCIPY

from usv_mujoco import suite
from usv_mujoco.suite import constants
from usv_mujoco.suite.task import REWARD_COLOURS

TASKS = [task for _, task in suite.ALL_TASKS]


def load(task="path_planning", seed=0, environment_kwargs=None, **kwargs):
    return suite.load("usv", task, task_kwargs={"random": seed, **kwargs},
                      environment_kwargs=environment_kwargs)


def episode_length(env, action=2) -> int:
    env.reset()
    steps = 0
    while not env.step(action).last():
        steps += 1
    return steps + 1


# -- environment_kwargs ----------------------------------------------------------------------
def test_time_limit_is_an_environment_argument_too():
    env = load("obstacle_avoidance", environment_kwargs={"time_limit": 1.0})
    assert episode_length(env) == 5
    assert episode_length(load("obstacle_avoidance", time_limit=1.0)) == 5
    with pytest.raises(ValueError, match="time_limit given twice"):
        load(time_limit=1.0, environment_kwargs={"time_limit": 2.0})
    with pytest.raises(ValueError, match="time_limit must be a positive number"):
        load(environment_kwargs={"time_limit": 0})


def test_n_sub_steps_refines_the_physics_within_the_control_step():
    fine = load(seed=3, environment_kwargs={"n_sub_steps": 10})
    coarse = load(seed=3, environment_kwargs={"control_timestep": 0.2})
    assert fine.physics.timestep() == pytest.approx(0.02)
    assert coarse.physics.timestep() == pytest.approx(constants.PHYSICS_TIMESTEP_S)
    assert fine.control_timestep() == pytest.approx(coarse.control_timestep()) == 0.2
    fine.reset()
    coarse.reset()
    for _ in range(20):
        a, b = fine.step(1), coarse.step(1)
    # The same manoeuvre, integrated twice as finely: the same place to a few centimetres.
    np.testing.assert_allclose(a.observation["usv_positions"], b.observation["usv_positions"],
                               atol=0.03)
    assert not np.array_equal(a.observation["usv_positions"], b.observation["usv_positions"])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"control_timestep": 0.1}, "control_timestep must be the scenes' 0.2 s"),
    ({"n_sub_steps": 0}, "n_sub_steps must be an integer >= 1"),
    ({"n_sub_steps": 2.5}, "n_sub_steps must be an integer >= 1"),
    ({"n_sub_steps": 5, "control_timestep": 0.2}, "either n_sub_steps or control_timestep"),
    ({"flat_observation": "yes"}, "flat_observation must be True or False"),
    ({"legacy_step": False}, r"unknown environment_kwargs \['legacy_step'\]; valid .*n_sub_step"),
])
def test_bad_environment_kwargs_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        load(environment_kwargs=kwargs)


@pytest.mark.parametrize("task", TASKS)
def test_flat_observation_and_its_spec(task):
    flat = load(task, seed=4, environment_kwargs={"flat_observation": True})
    nested = load(task, seed=4)
    spec = flat.observation_spec()[control.FLAT_OBSERVATION_KEY]
    nested_spec = nested.observation_spec()
    assert list(flat.observation_spec()) == [control.FLAT_OBSERVATION_KEY]
    assert spec.shape == (sum(s.shape and math.prod(s.shape) for s in nested_spec.values()),)
    for a, b in ((flat.reset(), nested.reset()), (flat.step(1), nested.step(1))):
        value = a.observation[control.FLAT_OBSERVATION_KEY]
        np.testing.assert_array_equal(
            value, np.concatenate([np.ravel(v) for v in b.observation.values()]))
        spec.validate(value)


# -- visualize_reward and tags ---------------------------------------------------------------
def hull_rgba(env) -> np.ndarray:
    return env.physics.named.model.mat_rgba["usv_hull"].copy()


def test_visualize_reward_colours_the_hull_by_the_reward_case():
    assert load().task.visualize_reward is False
    env = suite.load("usv", "path_planning", task_kwargs={"random": 0}, visualize_reward=True)
    own = hull_rgba(env)
    env.reset()
    seen = set()
    while True:
        timestep = env.step(2)
        (case,) = env.task.reward_terms
        np.testing.assert_allclose(hull_rgba(env), REWARD_COLOURS.get(case, own), atol=1e-7)
        seen.add(case)
        if timestep.last():
            break
    assert {"progress", "collision"} <= seen
    env.reset()
    np.testing.assert_array_equal(hull_rgba(env), own)
    with pytest.raises(ValueError, match="visualize_reward must be True or False"):
        suite.load("usv", "path_planning", visualize_reward=1)


def test_without_visualize_reward_the_hull_keeps_its_colour():
    env = load()
    own = hull_rgba(env)
    episode_length(env)
    np.testing.assert_array_equal(hull_rgba(env), own)


def test_benchmarking_tag_is_the_main_scene_and_its_variants():
    assert suite.BENCHMARKING == tuple(("usv", t) for t in (
        "path_planning", "path_planning_current", "path_planning_noisy", "path_planning_wind",
        "path_planning_waves", "path_planning_storm"))
    assert set(suite.BENCHMARKING) | set(suite.EXTRA) == set(suite.ALL_TASKS)
    assert not set(suite.BENCHMARKING) & set(suite.EXTRA)


# -- copies ----------------------------------------------------------------------------------
def play(env, actions) -> list:
    out = []
    for action in actions:
        ts = env.step(int(action))
        out.append((ts.step_type, ts.reward, ts.discount,
                    np.concatenate([np.ravel(v) for v in ts.observation.values()])))
    return out


def same_steps(a: list, b: list) -> bool:
    return len(a) == len(b) and all(
        x[0] == y[0] and x[1] == y[1] and x[2] == y[2] and np.array_equal(x[3], y[3])
        for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("task", TASKS)
def test_copies_continue_exactly_as_the_original(task):
    env = load(task, seed=8, environment_kwargs={"time_limit": 12.0})
    env.reset()
    actions = np.random.default_rng(4).integers(0, 5, 300)
    play(env, actions[:17])
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    expected = play(env, actions[17:])
    assert sum(step[0] == dm_env.StepType.LAST for step in expected) >= 3  # episodes restart
    for twin in twins:
        assert twin.physics.data.ptr is not env.physics.data.ptr
        assert same_steps(play(twin, actions[17:]), expected)


def test_a_copy_keeps_the_random_state_and_the_physics_state():
    env = load("path_planning_current", seed=5)
    env.reset()
    play(env, [2, 1, 1, 3])
    twin = copy.deepcopy(env)
    a, b = env.task.random.get_state(), twin.task.random.get_state()
    assert a[0] == b[0] and np.array_equal(a[1], b[1]) and a[2:] == b[2:]
    np.testing.assert_array_equal(twin.physics.get_state(), env.physics.get_state())
    np.testing.assert_array_equal(twin.physics.data.userdata, env.physics.data.userdata)
    assert twin.physics.current() == env.physics.current() != (0.0, 0.0)


def test_physics_copy_steps_on_as_the_original():
    env = load("path_planning", seed=2)
    env.reset()
    play(env, [2, 2, 1])
    physics = env.physics
    twin = physics.copy()
    for p in (physics, twin):
        p.command_thrust(np.array([20.0]), np.array([5.0]))
        p.step(5)
    np.testing.assert_array_equal(twin.data.qpos, physics.data.qpos)
    np.testing.assert_array_equal(twin.obstacle_positions(), physics.obstacle_positions())
    assert twin.data.ptr is not physics.data.ptr


def test_a_batch_copies_into_a_twin():
    batch = suite.load_batch("usv", "path_planning_noisy", 3, seeds=0, task_kwargs={
        "time_limit": 10.0})
    batch.reset()
    rng = np.random.default_rng(1)
    for _ in range(12):
        batch.step(rng.integers(0, 5, 3))
    twins = [copy.deepcopy(batch), pickle.loads(pickle.dumps(batch))]
    actions = rng.integers(0, 5, (120, 3))
    expected = [batch.step(a) for a in actions]
    assert sum(int((ts.step_type == dm_env.StepType.LAST).sum()) for ts in expected) >= 3
    for twin in twins:
        assert all(mine.data is not part.data
                   for mine, part in zip(twin.physics, batch.physics, strict=True))
        for a, want in zip(actions, expected, strict=True):
            got = twin.step(a)
            np.testing.assert_array_equal(got.reward, want.reward)
            for key in want.observation:
                np.testing.assert_array_equal(got.observation[key], want.observation[key])


# -- imports ---------------------------------------------------------------------------------
def test_loading_and_stepping_needs_neither_scipy_nor_filterpy():
    code = (WITHOUT_SCIPY +
            "from usv_mujoco import suite\n"
            "for _, task in suite.ALL_TASKS:\n"
            "    env = suite.load('usv', task, task_kwargs={'random': 0})\n"
            "    env.reset()\n"
            "    [env.step(2) for _ in range(5)]\n"
            "print(sorted(m for m in ('scipy', 'filterpy', 'dm_control.suite', 'torch')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_dm_controls_pixels_wrapper_renders_a_task():
    code = ("from dm_control.suite.wrappers import pixels\nfrom usv_mujoco import suite\n"
            "env = pixels.Wrapper(suite.load('usv', 'path_planning', task_kwargs={'random': 0},"
            " visualize_reward=True), pixels_only=False,"
            " render_kwargs={'camera_id': 'top', 'height': 48, 'width': 64})\n"
            "first = env.reset().observation['pixels']\n"
            "spec = env.observation_spec()['pixels']\n"
            "print(first.shape, spec.shape, first.dtype, first.std() > 0, 'goal_offset' in"
            " env.observation_spec())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    if out.returncode != 0 and re.search(r"EGL|OpenGL|GL context|gladLoadGL", out.stderr):
        pytest.skip(f"dm_control cannot render here: {out.stderr.strip().splitlines()[-1]}")
    assert out.stdout.strip() == "(48, 64, 3) (48, 64, 3) uint8 True True", out.stderr
