"""The Gymnasium wrapper: API conformance, seeding, episode ends, observation layout, rendering."""

from __future__ import annotations

import importlib
import math
import sys
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.error import ResetNeeded  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from usv_mujoco import suite  # noqa: E402
from usv_mujoco.envs import gym as usv_gym  # noqa: E402
from usv_mujoco.envs import rendering  # noqa: E402
from usv_mujoco.suite import scene  # noqa: E402

IDS = {
    "USV/ObstacleAvoidance-v0": "obstacle_avoidance",
    "USV/GoalApproaching-v0": "goal_approaching",
    "USV/PathPlanning-v0": "path_planning",
    "USV/PathPlanningCurrent-v0": "path_planning_current",
    "USV/PathPlanningNoisy-v0": "path_planning_noisy",
}


def make(env_id: str = "USV/PathPlanning-v0", **kwargs) -> usv_gym.USVGymEnv:
    return gymnasium.make(env_id, **kwargs).unwrapped


@pytest.fixture(scope="module")
def render_failure() -> str | None:
    """Why no GL backend can be created here, or None when rendering works."""
    env = make(render_mode="rgb_array", width=8, height=8)
    try:
        env.reset(seed=0)
        env.render()
    except RuntimeError as err:
        return str(err)
    finally:
        env.close()
    return None


def greedy_to_goal(env: usv_gym.USVGymEnv, obs: np.ndarray) -> int:
    """The course index closest to the bearing of the goal."""
    dx, dy = obs[env.observation_slices()["goal_offset"]]
    bearing = math.atan2(dy, dx)
    errors = [abs(math.remainder(bearing - c, 2 * math.pi)) for c in scene.ACTION_COURSES_RAD]
    return int(np.argmin(errors))


def run_to_goal(env: usv_gym.USVGymEnv, seed: int):
    obs, _ = env.reset(seed=seed)
    for n in range(1, 400):
        obs, reward, terminated, truncated, info = env.step(greedy_to_goal(env, obs))
        if terminated or truncated:
            return n, reward, terminated, truncated, info
    raise AssertionError("the episode did not end")


# -- registration ----------------------------------------------------------------------------
def test_one_id_per_suite_task_and_registration_is_idempotent():
    assert usv_gym.ENV_IDS == IDS
    assert set(IDS.values()) == {task for _, task in suite.ALL_TASKS}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        usv_gym.register_envs()
        importlib.reload(usv_gym)
    assert not caught, [str(w.message) for w in caught]
    for env_id, task in IDS.items():
        assert gymnasium.spec(env_id).kwargs == {"task_name": task}


def test_import_without_gymnasium_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)
    monkeypatch.delitem(sys.modules, "usv_mujoco.envs.gym")
    with pytest.raises(ImportError, match=r"pip install usv-mujoco\[gymnasium\]"):
        importlib.import_module("usv_mujoco.envs.gym")


@pytest.mark.parametrize("env_id", list(IDS))
def test_check_env_passes_without_warnings(env_id, render_failure):
    env = make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=render_failure is not None)
    env.close()
    assert not caught, [str(w.message) for w in caught]


def test_task_kwargs_reach_the_suite():
    env = make("USV/PathPlanningNoisy-v0", sensor_noise_std=0.5, terminate_on_collision=False)
    assert env.dm_env.task.core.sensor.noise_std_m == 0.5
    assert env.dm_env.task.core.sensor.tracker == "kalman"
    assert not env.dm_env.task.core.terminate_on_collision
    with pytest.raises(ValueError, match="valid task_kwargs"):
        make(noise=1.0)


# -- seeding ---------------------------------------------------------------------------------
def trajectory(env: usv_gym.USVGymEnv, seed: int, steps: int = 40) -> list:
    actions = np.random.default_rng(99).integers(0, 5, steps)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(int(action))
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs)
    return out


def same(a, b) -> bool:
    return gymnasium.utils.env_checker.data_equivalence(a, b, exact=True)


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
def test_goal_reach_terminates():
    env = make("USV/GoalApproaching-v0")
    n, reward, terminated, truncated, info = run_to_goal(env, seed=0)
    assert (terminated, truncated) == (True, False)
    assert reward == pytest.approx(1.5)
    assert info["reward_terms"] == {"success": 1.5}
    flags = info["flags"]
    assert flags["goal_reached"] and flags["success"] and not flags["collided"]
    assert flags["time_to_goal_s"] == pytest.approx(n * scene.CONTROL_TIMESTEP_S)
    assert flags["path_length_m"] > 0
    with pytest.raises(ResetNeeded):
        env.step(0)


def test_time_limit_truncates():
    env = make("USV/ObstacleAvoidance-v0", time_limit=1.0)
    env.reset(seed=0)
    ends = [env.step(2)[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]
    assert env.dm_env.task.flags.time_s == pytest.approx(1.0)
    with pytest.raises(ResetNeeded):
        env.step(2)
    env.reset()
    assert env.step(2)[2:4] == (False, False)


def test_goal_on_the_time_limit_step_counts_as_terminated():
    n, *_ = run_to_goal(make("USV/GoalApproaching-v0"), seed=0)
    env = make("USV/GoalApproaching-v0", time_limit=(n - 0.5) * scene.CONTROL_TIMESTEP_S)
    m, _, terminated, truncated, info = run_to_goal(env, seed=0)
    assert m == n and info["flags"]["goal_reached"]
    assert (terminated, truncated) == (True, False)


def test_info_holds_plain_values():
    env = make()
    _, info = env.reset(seed=0)
    assert info["reward_terms"] == {}
    assert info["flags"]["time_to_goal_s"] is None  # NaN in the suite
    _, _, _, _, info = env.step(2)
    assert set(info["reward_terms"]) <= {"collision", "success", "near_miss", "progress"}
    for value in [*info["flags"].values(), *info["reward_terms"].values()]:
        assert type(value) in (bool, int, float, str, type(None)), value
    assert {"success", "goal_reached", "collided", "path_length_m"} <= set(info["flags"])


def test_step_before_reset_raises():
    with pytest.raises(ResetNeeded):
        make().step(0)


# -- spaces ----------------------------------------------------------------------------------
def test_observation_layout_and_bounds():
    env = make()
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


# -- rendering -------------------------------------------------------------------------------
def test_render(render_failure):
    if render_failure is not None:
        pytest.skip(f"no OpenGL backend can be created: {render_failure}")
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 0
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
