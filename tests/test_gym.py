"""The Gymnasium environment: registration, API conformance, seeding, episode ends, info,
observation options, copies and rendering."""

from __future__ import annotations

import copy
import importlib
import math
import pickle
import subprocess
import sys
import warnings

import numpy as np
import pytest
from without_scipy import WITHOUT_SCIPY

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.error import ResetNeeded  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

import usv_mujoco.gym  # noqa: E402
from usv_mujoco import suite  # noqa: E402
from usv_mujoco.envs import gym_env as usv_gym  # noqa: E402
from usv_mujoco.envs import info as usv_info  # noqa: E402
from usv_mujoco.envs import registration, rendering  # noqa: E402
from usv_mujoco.envs import spaces as usv_spaces  # noqa: E402
from usv_mujoco.suite import constants  # noqa: E402
from usv_mujoco.suite.views import scene_view  # noqa: E402

IDS = {
    "USV/ObstacleAvoidance-v0": "obstacle_avoidance",
    "USV/GoalApproaching-v0": "goal_approaching",
    "USV/PathPlanning-v0": "path_planning",
    "USV/PathPlanningCurrent-v0": "path_planning_current",
    "USV/PathPlanningNoisy-v0": "path_planning_noisy",
    "USV/PathPlanningWind-v0": "path_planning_wind",
    "USV/PathPlanningWaves-v0": "path_planning_waves",
    "USV/PathPlanningStorm-v0": "path_planning_storm",
}
SCALED_IDS = {gym_id.replace("-v0", "Scaled-v0"): task for gym_id, task in IDS.items()}


def make(env_id: str = "USV/PathPlanning-v0", **kwargs) -> usv_gym.USVGymEnv:
    return gymnasium.make(env_id, **kwargs).unwrapped


def same(a, b) -> bool:
    """Exactly equal, NaN equal to NaN, through tuples, lists and dicts."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return (isinstance(b, np.ndarray) and a.dtype == b.dtype
                and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


def fresh_python(code: str) -> str:
    """Run ``code`` in a new interpreter (nothing imported) and return its stdout."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return out.stdout.strip()


def greedy_to_goal(env: usv_gym.USVGymEnv, obs: np.ndarray) -> int:
    """The course index closest to the bearing of the goal."""
    dx, dy = obs[env.observation_slices()["goal_offset"]]
    bearing = math.atan2(dy, dx)
    errors = [abs(math.remainder(bearing - c, 2 * math.pi)) for c in constants.ACTION_COURSES_RAD]
    return int(np.argmin(errors))


def run_to_goal(env, seed: int):
    obs, _ = env.reset(seed=seed)
    for n in range(1, 400):
        obs, reward, terminated, truncated, info = env.step(greedy_to_goal(env.unwrapped, obs))
        if terminated or truncated:
            return n, reward, terminated, truncated, info
    raise AssertionError("the episode did not end")


# -- registration ----------------------------------------------------------------------------
def test_one_id_per_suite_task_with_the_scenes_episode_length():
    assert usv_mujoco.gym.ENV_IDS == registration.ENV_IDS == IDS
    assert tuple(registration.TASKS) == suite.TASKS_BY_DOMAIN["usv"]
    assert registration.MAX_EPISODE_STEPS == round(
        constants.TIME_LIMIT_S / constants.CONTROL_TIMESTEP_S)
    for env_id, task in IDS.items():
        spec = gymnasium.spec(env_id)
        assert spec.kwargs == {"task_name": task}
        assert spec.max_episode_steps == 300
        assert spec.vector_entry_point == "usv_mujoco.envs.vector:USVVectorEnv"
        assert gymnasium.make(env_id).spec.max_episode_steps == 300


def test_the_scaled_ids_are_the_v0_ids_with_the_float32_scaled_observation():
    assert usv_mujoco.gym.SCALED_ENV_IDS == SCALED_IDS
    assert tuple(registration.ID_SUFFIXES) == usv_spaces.OBSERVATIONS
    for env_id, task in SCALED_IDS.items():
        spec = gymnasium.spec(env_id)
        assert spec.kwargs == {"task_name": task, "observation": "scaled"}
        assert spec.max_episode_steps == 300
        assert spec.vector_entry_point == "usv_mujoco.envs.vector:USVVectorEnv"
        assert registration.env_id(task, "scaled") == env_id
    scaled = gymnasium.make("USV/PathPlanningScaled-v0")
    v0 = gymnasium.make("USV/PathPlanning-v0", observation="scaled")
    assert scaled.observation_space == v0.observation_space
    assert scaled.observation_space.dtype == np.float32
    assert gymnasium.make("USV/PathPlanning-v0").observation_space.dtype == np.float64
    runs = []
    for env in (scaled, v0):
        obs, _ = env.reset(seed=3)
        run = [obs]
        for action in np.random.default_rng(0).integers(0, 5, 30):
            run.extend(env.step(int(action))[:4])
        runs.append(run)
    assert all(np.array_equal(a, b) for a, b in zip(*runs, strict=True))


def test_env_id_names_the_observation_options():
    with pytest.raises(ValueError, match=r"unknown observation 'float32'; valid: \['raw', "
                                         r"'scaled'\]"):
        registration.env_id("path_planning", "float32")


def test_registration_is_idempotent():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        registration.register_envs()
        importlib.reload(usv_mujoco.gym)
    assert not caught, [str(w.message) for w in caught]


@pytest.mark.parametrize("module", ["usv_mujoco.gym", "usv_mujoco.envs.gym_env"])
def test_import_without_gymnasium_names_the_extra(module, monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)
    for name in (module, "usv_mujoco.envs.registration", "usv_mujoco.envs.gym_env"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    with pytest.raises(ImportError, match=r"pip install usv-mujoco\[gymnasium\]"):
        importlib.import_module(module)


def test_the_module_qualified_id_needs_nothing_imported_first():
    code = ("import gymnasium, sys\n"
            "assert 'usv_mujoco' not in sys.modules\n"
            "env = gymnasium.make('usv_mujoco.gym:USV/PathPlanningNoisy-v0')\n"
            "env.reset(seed=0)\n"
            "print(env.spec.id, env.spec.max_episode_steps,"
            " sorted(i for i in gymnasium.registry if i.startswith('USV/')))")
    assert fresh_python(code) == ("USV/PathPlanningNoisy-v0 300 "
                                  + str(sorted([*IDS, *SCALED_IDS])))


def test_importing_registers_without_scipy_torch_or_the_simulator():
    code = ("import sys, usv_mujoco.gym, gymnasium\n"
            "print(sorted(m for m in ('scipy', 'torch', 'dm_control', 'mujoco', 'numba',"
            " 'usv_mujoco.suite.usv') if m in sys.modules),"
            " 'USV/PathPlanning-v0' in gymnasium.registry)")
    assert fresh_python(code) == "[] True"


def test_making_and_stepping_every_task_needs_no_scipy_or_torch():
    code = (WITHOUT_SCIPY +
            "import gymnasium, usv_mujoco.gym\n"
            "for env_id in usv_mujoco.gym.ENV_IDS:\n"
            "    env = gymnasium.make(env_id)\n"
            "    env.reset(seed=0)\n"
            "    [env.step(2) for _ in range(5)]\n"
            "print(sorted(m for m in ('scipy', 'torch', 'filterpy') if m in sys.modules))")
    assert fresh_python(code) == "[]"


# -- API conformance -------------------------------------------------------------------------
@pytest.mark.parametrize("observation", ["raw", "scaled"])
@pytest.mark.parametrize("env_id", list(IDS))
def test_check_env_passes_without_warnings(env_id, observation, render_failure):
    env = make(env_id, observation=observation)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=render_failure is not None)
    env.close()
    assert not caught, [str(w.message) for w in caught]


def test_task_kwargs_reach_the_suite_and_bad_ones_are_named():
    env = make("USV/PathPlanningNoisy-v0", sensor_noise_std=0.5, terminate_on_collision=False)
    assert env.dm_env.task.core.sensor.noise_std_m == 0.5
    assert env.dm_env.task.core.sensor.tracker == "kalman"
    assert not env.dm_env.task.core.terminate_on_collision
    with pytest.raises(ValueError, match=r"unknown task_kwargs \['noise'\]; valid.*vessel"):
        make(noise=1.0)
    with pytest.raises(ValueError, match="time_limit=1.0 .*max_episode_steps"):
        make(time_limit=1.0)
    with pytest.raises(ValueError, match="unknown task_kwargs.*random.*reset\\(seed"):
        make(random=3)
    with pytest.raises(ValueError, match=r"unknown observation 'pixels'; valid: \['raw', 'scal"):
        make(observation="pixels")


# -- seeding ---------------------------------------------------------------------------------
def trajectory(env, seed: int, steps: int = 40) -> list:
    actions = np.random.default_rng(99).integers(0, 5, steps)
    obs, info = env.reset(seed=seed)
    out = [obs, info]
    for action in actions:
        result = env.step(int(action))
        out.append(result)
        if result[2] or result[3]:
            out.append(env.reset())
    return out


@pytest.mark.parametrize("env_id", ["USV/PathPlanningCurrent-v0", "USV/PathPlanningNoisy-v0"])
def test_same_seed_same_episode(env_id):
    first, second = make(env_id), make(env_id)
    assert same(trajectory(first, seed=7), trajectory(second, seed=7))
    assert same(trajectory(first, seed=7), trajectory(first, seed=7))
    assert not np.array_equal(first.reset(seed=7)[0], first.reset(seed=8)[0])


def test_unseeded_resets_continue_the_seeded_stream():
    env = make()
    env.reset(seed=3)
    after_3 = [env.reset()[0] for _ in range(3)]
    env.reset(seed=3)
    assert same(after_3, [env.reset()[0] for _ in range(3)])


# -- episode ends ----------------------------------------------------------------------------
def test_goal_reach_terminates_with_is_success():
    env = gymnasium.make("USV/GoalApproaching-v0")
    n, reward, terminated, truncated, info = run_to_goal(env, seed=0)
    assert (terminated, truncated) == (True, False)
    assert reward == pytest.approx(1.5)
    assert info["is_success"] is True and info["goal_reached"] and not info["collided"]
    assert info["reward_success"] == 1.5 and info["reward_progress"] == 0.0
    assert info["time_to_goal_s"] == pytest.approx(n * constants.CONTROL_TIMESTEP_S)
    assert info["steps"] == n and info["path_length_m"] > 0
    with pytest.raises(ResetNeeded):
        env.step(0)


def test_collision_terminates_without_success():
    env = gymnasium.make("USV/PathPlanning-v0")
    env.reset(seed=0)
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(2)
        if terminated or truncated:
            break
    assert (terminated, truncated) == (True, False)
    assert info["collided"] and info["is_success"] is False
    assert reward == info["reward_collision"] == -1.5


def test_the_spec_time_limit_truncates():
    env = gymnasium.make("USV/ObstacleAvoidance-v0", max_episode_steps=5)
    env.reset(seed=0)
    ends = [env.step(2)[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]
    assert env.unwrapped.dm_env.task.flags.time_s == pytest.approx(1.0)
    env.reset()
    assert env.step(2)[2:4] == (False, False)
    unlimited = gymnasium.make("USV/ObstacleAvoidance-v0", max_episode_steps=None)
    unlimited.reset(seed=0)
    assert all(not any(unlimited.step(2)[2:4]) for _ in range(5))


def test_a_goal_on_the_last_allowed_step_is_terminated_and_truncated():
    n, *_ = run_to_goal(gymnasium.make("USV/GoalApproaching-v0"), seed=0)
    env = gymnasium.make("USV/GoalApproaching-v0", max_episode_steps=n)
    m, _, terminated, truncated, info = run_to_goal(env, seed=0)
    assert m == n and info["is_success"]
    assert (terminated, truncated) == (True, True)  # Gymnasium's TimeLimit reports both


def test_info_is_flat_numbers_with_the_same_keys_every_step():
    env = make()
    _, info = env.reset(seed=0)
    keys = ["is_success", *suite.load("usv", "path_planning").task.core.flags,
            *usv_info.REWARD_KEYS]
    assert list(info) == keys
    assert info["is_success"] is False and info["time_to_goal_s"] == math.inf
    assert all(info[k] == 0.0 for k in usv_info.REWARD_KEYS)
    for _ in range(20):
        _, reward, _, _, info = env.step(2)
        assert list(info) == keys
        assert all(type(v) in (bool, int, float) for v in info.values()), info
        assert sum(info[k] for k in usv_info.REWARD_KEYS) == pytest.approx(reward)
        assert {k for k in usv_info.REWARD_KEYS if info[k]} == {
            f"reward_{k}" for k in env.dm_env.task.reward_terms if env.dm_env.task.reward_terms[k]}


def test_step_before_reset_raises():
    with pytest.raises(ResetNeeded):
        make().step(0)


# -- observations ----------------------------------------------------------------------------
def test_raw_observation_layout_and_bounds():
    env = make()
    assert env.observation == "raw"
    assert env.observation_keys == (
        "usv_positions", "heading", "body_velocity", "obstacle_positions", "goal_offset"
    )
    assert env.observation_space.shape == (31,)
    assert env.observation_space.dtype == np.float64
    assert env.observation_slices()["obstacle_positions"] == slice(11, 29)
    assert env.observation_slices()["goal_offset"] == slice(29, 31)
    assert env.observation_space.high[env.observation_slices()["goal_offset"]].tolist() == [24] * 2
    obs, _ = env.reset(seed=1)
    actions = np.random.default_rng(0).integers(0, 5, 60)
    for action in actions:
        assert obs in env.observation_space
        parts = env.unflatten_observation(obs)
        raw = env.dm_env.task.get_observation(env.dm_env.physics)
        for key in env.observation_keys:
            np.testing.assert_array_equal(parts[key], raw[key])
        np.testing.assert_allclose(np.linalg.norm(parts["heading"]), 1.0)
        np.testing.assert_allclose(
            parts["goal_offset"],
            env.dm_env.physics.goal_position() - parts["usv_positions"][-1],
        )
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()


@pytest.mark.parametrize("env_id", list(IDS))
def test_scaled_observation_is_the_learners_view_bit_for_bit(env_id):
    env = make(env_id, observation="scaled")
    view = scene_view(env.dm_env.task.scene)
    assert env.observation == "scaled" and env.observation_space.dtype == np.float32
    assert env.observation_keys == view.keys
    obs, _ = env.reset(seed=2)
    for action in np.random.default_rng(1).integers(0, 5, 40):
        raw = env.dm_env.task.get_observation(env.dm_env.physics)
        np.testing.assert_array_equal(obs, view(raw))
        assert obs in env.observation_space
        obs, _, terminated, truncated, _ = env.step(int(action))
        if terminated or truncated:
            obs, _ = env.reset()


def test_scaled_bounds_are_the_views_of_the_raw_bounds():
    env = make(observation="scaled")
    space, sl = env.observation_space, env.observation_slices()
    expected = {"usv_positions": 1.2, "heading": 1.0, "body_velocity": 5.0,
                "obstacle_positions": 2.4, "goal_offset": 2.4}
    for key, bound in expected.items():
        np.testing.assert_array_equal(space.high[sl[key]], np.float32(bound))
        np.testing.assert_array_equal(space.low[sl[key]], -np.float32(bound))
    # The extremes: every entry at its raw bound, the vessel at the opposite one.
    raw_space = make().observation_space
    view = scene_view("path_planning")
    for sign in (1.0, -1.0):
        corner = make().unflatten_observation(sign * raw_space.high)
        corner["usv_positions"] = -corner["usv_positions"]
        assert view(corner) in space
        np.testing.assert_array_equal(np.abs(view(corner)), space.high)  # reaches every bound


# -- actions ---------------------------------------------------------------------------------
@pytest.mark.parametrize("action", [5, -1, 2.0, "1", True, None, np.array([1, 2]), np.float64(1)])
def test_invalid_action_raises_and_changes_nothing(action):
    env, reference = make(), make()
    env.reset(seed=4)
    reference.reset(seed=4)
    with pytest.raises(ValueError):
        env.step(action)
    assert same(env.step(3), reference.step(3))


@pytest.mark.parametrize("action", [np.int64(1), np.int32(1), np.array(1)])
def test_numpy_integer_actions_pass(action):
    env, reference = make(), make()
    env.reset(seed=4)
    reference.reset(seed=4)
    assert same(env.step(action), reference.step(1))


def test_course_action_mode_is_a_box_of_radians():
    env = make(action_mode="course")
    assert env.action_space == gymnasium.spaces.Box(-math.pi, math.pi, (1,), np.float64)
    with pytest.warns(UserWarning, match="symmetric and normalized"):  # radians, on purpose
        check_env(env, skip_render_check=True)
    discrete = make()
    env.reset(seed=5)
    discrete.reset(seed=5)
    north = np.array([math.pi / 2])
    assert same(env.step(north)[:4], discrete.step(2)[:4])
    with pytest.raises(ValueError, match=r"\[-pi, pi\]"):
        env.step(np.array([4.0]))


# -- copies ----------------------------------------------------------------------------------
def play(env, actions) -> list:
    out = []
    for action in actions:
        result = env.step(int(action))
        out.append(result)
        if result[2] or result[3]:
            out.append(env.reset())
    return out


@pytest.mark.parametrize("observation", ["raw", "scaled"])
@pytest.mark.parametrize("env_id", ["USV/PathPlanningNoisy-v0", "USV/PathPlanningCurrent-v0",
                                    "USV/GoalApproaching-v0"])
def test_copies_continue_exactly_as_the_original(env_id, observation):
    env = gymnasium.make(env_id, observation=observation, max_episode_steps=60)
    env.reset(seed=11)
    actions = np.random.default_rng(5).integers(0, 5, 400)
    play(env, actions[:25])
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    expected = play(env, actions[25:])
    assert sum(r[2] or r[3] for r in expected if len(r) == 5) >= 3  # across episode ends
    for twin in twins:
        assert same(play(twin, actions[25:]), expected)


def test_a_copy_is_independent_of_its_original():
    env = gymnasium.make("USV/PathPlanning-v0")
    env.reset(seed=0)
    play(env, [2, 2, 1])
    twin, reference = copy.deepcopy(env), copy.deepcopy(env)
    play(env, [0] * 30)  # the original goes its own way
    env.reset(seed=99)
    actions = np.random.default_rng(6).integers(0, 5, 80)
    assert same(play(twin, actions), play(reference, actions))
    assert twin.unwrapped.dm_env.physics.data.ptr is not env.unwrapped.dm_env.physics.data.ptr


# -- rendering -------------------------------------------------------------------------------
def test_render(render_failure):
    if render_failure is not None:
        pytest.skip(f"no OpenGL backend can be created: {render_failure}")
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 0
    twin = copy.deepcopy(env)
    np.testing.assert_array_equal(twin.render(), frame)
    env.step(2)
    assert env.render() is not frame
    env.close()
    env.close()
    small = make("USV/GoalApproaching-v0", render_mode="rgb_array", width=64, height=48)
    small.reset(seed=0)
    assert small.render().shape == (48, 64, 3)
    small.close()


def test_render_without_backend_explains(monkeypatch):
    monkeypatch.setattr(rendering, "_backends", lambda: [])
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="OpenGL backend.*libegl1.*libosmesa6.*MUJOCO_GL=egl"):
        env.render()


def test_backend_order(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert rendering._backends() == ["osmesa"]
    monkeypatch.setenv("MUJOCO_GL", "off")
    with pytest.raises(RuntimeError, match="disabled by MUJOCO_GL"):
        rendering._backends()
    if sys.platform.startswith("linux"):
        for name in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
            monkeypatch.delenv(name, raising=False)
        assert rendering._backends() == ["egl", "osmesa"]
        monkeypatch.setenv("DISPLAY", ":0")
        assert rendering._backends() == ["glfw", "egl", "osmesa"]


def test_render_mode_checks():
    with pytest.raises(ValueError, match="render_mode"):
        usv_gym.USVGymEnv("path_planning", render_mode="human")
    env = make()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    with pytest.raises(ValueError, match="offscreen buffer"):
        make(render_mode="rgb_array", width=4096)


def test_usv_mujoco_gym_offers_the_classes_on_first_use():
    from usv_mujoco.envs.vector import USVVectorEnv

    assert usv_mujoco.gym.USVGymEnv is usv_gym.USVGymEnv
    assert usv_mujoco.gym.USVVectorEnv is USVVectorEnv
    with pytest.raises(AttributeError, match="has no attribute 'Nope'"):
        usv_mujoco.gym.Nope  # noqa: B018
