"""The dm_control suite: spec conformance, determinism and the scenes' statistics."""

import math

import mujoco
import numpy as np
import pytest
from dm_control.rl import control
from dm_env import test_utils

from usv_mujoco import VesselParams, suite
from usv_mujoco.suite import constants
from usv_mujoco.suite.core import goal_distance
from usv_mujoco.suite.scenes import SCENE_OBSERVATIONS

TASKS = [task for _, task in suite.ALL_TASKS]


def place(physics, x: float, y: float, psi: float) -> None:
    """Put the vessel at rest at (x, y, psi)."""
    physics.place_vessels([0], np.array([x]), np.array([y]), np.array([psi]))


def to_goal(physics) -> float:
    """Distance from the vessel's centre to the goal rectangle (0 inside it), m."""
    return goal_distance(*physics.usv_position(), *physics.goal_position())


def load(task, seed=0, **kwargs):
    return suite.load("usv", task, task_kwargs={"random": seed, **kwargs})


def _conformance_case(task_name):
    class Conformance(test_utils.EnvironmentTestMixin):
        def make_object_under_test(self):
            return load(task_name, seed=3)

    import unittest

    return type(f"TestConformance_{task_name}", (Conformance, unittest.TestCase), {})


for _task in TASKS:
    globals()[f"TestConformance_{_task}"] = _conformance_case(_task)


def test_registry_and_tags():
    assert set(TASKS) >= {
        "obstacle_avoidance", "goal_approaching", "path_planning",
        "path_planning_current", "path_planning_noisy", "path_planning_wind",
        "path_planning_waves", "path_planning_storm",
    }
    assert {t for _, t in suite.PAPER} == {
        "obstacle_avoidance", "goal_approaching", "path_planning"
    }


@pytest.mark.parametrize(
    ("domain", "task", "match"),
    [
        ("boat", "path_planning", "valid domains.*usv"),
        ("usv", "swim", "valid tasks.*path_planning"),
    ],
)
def test_unknown_names_list_valid_ones(domain, task, match):
    with pytest.raises(ValueError, match=match):
        suite.load(domain, task)


def test_unknown_task_kwarg_lists_valid_ones():
    with pytest.raises(ValueError, match="valid task_kwargs.*sensor_noise_std"):
        suite.load("usv", "path_planning", task_kwargs={"noise": 1.0})
    with pytest.raises(ValueError, match="tracker"):
        load("path_planning", tracker="particle")


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"time_limit": math.nan}, "time_limit must be a positive number of seconds"),
    ({"time_limit": -1}, "time_limit must be a positive number of seconds"),
    ({"time_limit": 0.0}, "time_limit must be a positive number of seconds"),
    ({"time_limit": "60"}, "time_limit must be a positive number of seconds"),
    ({"terminate_on_collision": "no"}, "terminate_on_collision must be True or False, got 'no'"),
    ({"terminate_on_collision": 0}, "terminate_on_collision must be True or False, got 0"),
])
def test_bad_episode_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        load("path_planning", **kwargs)


def test_an_infinite_time_limit_is_no_limit():
    env = load("goal_approaching", time_limit=math.inf, terminate_on_collision=False)
    assert env.reset().first()


def rollout(env, steps=200, seed=0):
    rng = np.random.default_rng(seed)
    timesteps = [env.reset()]
    for _ in range(steps):
        if timesteps[-1].last():
            break
        timesteps.append(env.step(rng.integers(5)))
    return timesteps


@pytest.mark.parametrize("task", TASKS)
def test_same_seed_same_trajectory(task):
    a, b = rollout(load(task, seed=11)), rollout(load(task, seed=11))
    assert len(a) == len(b)
    for ta, tb in zip(a, b, strict=True):
        assert ta.reward == tb.reward
        for key in ta.observation:
            np.testing.assert_array_equal(ta.observation[key], tb.observation[key])


@pytest.mark.parametrize("task", TASKS)
def test_different_seeds_different_starts(task):
    first = [load(task, seed=s).reset().observation for s in range(4)]
    for key in first[0]:
        values = [o[key].tobytes() for o in first]
        if key in ("heading", "body_velocity"):
            continue  # every episode starts at rest, bow north
        assert len(set(values)) == 4, key


@pytest.mark.parametrize("task", TASKS)
def test_random_steps_are_clean_and_observations_vary(task):
    env = load(task, seed=5, terminate_on_collision=False)
    steps = rollout(env, steps=200, seed=1)
    assert len(steps) > 20
    for key in steps[0].observation:
        stacked = np.stack([ts.observation[key] for ts in steps])
        assert np.all(np.isfinite(stacked)), key
        assert np.ptp(stacked, axis=0).max() > 0, f"{key} constant over the episode"
    assert env.physics.data.warning.number.sum() == 0


@pytest.mark.parametrize("task", TASKS)
def test_every_model_element_is_named(task):
    model = load(task).physics.model.ptr
    for obj, count in [
        (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom),
        (mujoco.mjtObj.mjOBJ_SITE, model.nsite),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        (mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor),
    ]:
        for i in range(count):
            assert mujoco.mj_id2name(model, obj, i), f"unnamed {obj.name} #{i}"
    for i in range(1, model.nbody):
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i)


def test_observation_keys_per_scene():
    for task, keys in [
        ("obstacle_avoidance", SCENE_OBSERVATIONS["obstacle_avoidance"]),
        ("goal_approaching", SCENE_OBSERVATIONS["goal_approaching"]),
        ("path_planning", SCENE_OBSERVATIONS["path_planning"]),
    ]:
        assert tuple(load(task).observation_spec()) == keys
    main = set(SCENE_OBSERVATIONS["path_planning"])
    assert set(SCENE_OBSERVATIONS["obstacle_avoidance"]) <= main
    assert set(SCENE_OBSERVATIONS["goal_approaching"]) <= main


@pytest.mark.parametrize("bad", [5, -1, 2.0, np.nan, "1", True, np.array([1, 2])])
def test_invalid_actions_raise_and_leave_env_usable(bad):
    env = load("path_planning", seed=2)
    env.reset()
    before = env.physics.usv_position().copy()
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    np.testing.assert_array_equal(env.physics.usv_position(), before)
    assert not env.step(np.int64(2)).last()


def test_actions_steer_the_courses():
    for action, course in enumerate(constants.ACTION_COURSES_RAD):
        env = load("goal_approaching", seed=0)
        env.reset()
        place(env.physics, 0.0, -4.0, math.pi / 2)
        start = env.physics.usv_position()
        for _ in range(30):  # 6 s: turn, then run straight
            assert not env.step(action).last()
        before = env.physics.usv_position()
        for _ in range(10):
            env.step(action)
        move = env.physics.usv_position() - before
        assert np.linalg.norm(move) == pytest.approx(2.0, rel=0.1)  # 1 m/s cruise for 2 s
        heading = math.atan2(move[1], move[0])
        assert abs(math.remainder(heading - course, 2 * math.pi)) < math.radians(5), action
        assert np.linalg.norm(env.physics.usv_position() - start) > 4.0


def test_scene_statistics_over_1000_resets():
    pp = load("path_planning", seed=123)
    ga = load("goal_approaching", seed=321)
    usv, goals, obstacles, ends, ga_start = [], [], [], [], []
    for _ in range(1000):
        pp.reset()
        usv.append(pp.physics.usv_position())
        goals.append(pp.physics.goal_position())
        obstacles.append(pp.physics.obstacle_positions())
        ends.append(pp.task.traffic.ends[0].copy())
        ga.reset()
        ga_start.append(ga.physics.usv_position())
    usv, goals, ga_start = np.array(usv), np.array(goals), np.array(ga_start)
    obstacles, ends = np.array(obstacles), np.array(ends)
    # Vessel start: x ~ U[-2, 2], y = -8.
    assert np.all(np.abs(usv[:, 0]) <= 2.0) and np.all(usv[:, 1] == -8.0)
    assert usv[:, 0].std() == pytest.approx(4 / math.sqrt(12), rel=0.08)
    assert abs(usv[:, 0].mean()) < 0.15
    # Goal: centre x ~ U[-5, 5] at y = 8.
    assert np.all(np.abs(goals[:, 0]) <= 5.0) and np.all(goals[:, 1] == 8.0)
    assert goals[:, 0].std() == pytest.approx(10 / math.sqrt(12), rel=0.08)
    # Obstacles: uniform in 2 m squares around the start and end centres.
    for points, centres in ((obstacles, constants.OBSTACLE_START_CENTRES_M),
                            (ends, constants.OBSTACLE_END_CENTRES_M)):
        offsets = points - np.asarray(centres)
        assert np.all(np.abs(offsets) <= 1.0)
        assert np.abs(offsets.mean(axis=0)).max() < 0.08
        np.testing.assert_allclose(offsets.std(axis=0), 2 / math.sqrt(12), rtol=0.1)
    # Goal scene: x ~ U[-6, 6], y ~ U[-8, 4].
    assert np.all(np.abs(ga_start[:, 0]) <= 6.0)
    assert np.all((ga_start[:, 1] >= -8.0) & (ga_start[:, 1] <= 4.0))
    assert ga_start[:, 1].std() == pytest.approx(12 / math.sqrt(12), rel=0.08)


@pytest.mark.slow
def test_obstacles_never_collide_in_1000_episodes():
    env = load("path_planning", seed=7)
    closest = np.inf
    for _ in range(1000):
        env.reset()
        traffic = env.task.traffic
        for _ in range(int(30.0 / constants.CONTROL_TIMESTEP_S)):
            traffic.step(constants.CONTROL_TIMESTEP_S)
            p = traffic.positions[0]
            gaps = [np.linalg.norm(p[i] - p[j]) for i in range(3) for j in range(i + 1, 3)]
            closest = min(closest, min(gaps))
        np.testing.assert_allclose(traffic.positions[0], traffic.ends[0], atol=0.3)
    assert closest > 2 * constants.OBSTACLE_RADIUS_M, closest


def test_collision_terminates_in_training_and_is_recorded_otherwise():
    for terminate in (True, False):
        env = load("obstacle_avoidance", seed=0, terminate_on_collision=terminate)
        env.reset()
        obstacle = env.physics.obstacle_positions()[0]
        place(env.physics, obstacle[0], obstacle[1] - 1.2, math.pi / 2)
        ts = env.step(2)
        for _ in range(10):
            if ts.last() or env.task.flags.collided:
                break
            ts = env.step(2)
        assert env.task.flags.collided
        assert ts.last() == terminate
        assert env.task.reward_terms.get("collision") == -2.0 or not terminate


def test_reaching_the_goal_ends_with_the_bonus():
    env = load("goal_approaching", seed=0)
    env.reset()
    goal = env.physics.goal_position()
    place(env.physics, goal[0], goal[1] - 2.0, math.pi / 2)
    for _ in range(30):
        ts = env.step(2)
        if ts.last():
            break
    assert ts.last() and ts.discount == 0.0
    assert ts.reward == 1.5 and env.task.flags.goal_reached and env.task.flags.success


def test_progress_reward_follows_equation_7():
    env = load("goal_approaching", seed=4)
    env.reset()
    before = to_goal(env.physics)
    ts = env.step(2)
    after = to_goal(env.physics)
    assert ts.reward == pytest.approx(0.2 * (before - after) - 0.005)


def test_current_variant_draws_currents_up_to_limit():
    env = load("path_planning_current", seed=9)
    speeds = []
    for _ in range(50):
        env.reset()
        speeds.append(np.hypot(*env.physics.current()))
    assert max(speeds) <= constants.MAX_CURRENT_M_S and np.ptp(speeds) > 0.1


def test_vessel_kwarg_changes_the_hull():
    heavy = VesselParams.preset().replace({"mass": 20.0})
    env = load("path_planning", vessel=heavy)
    assert env.physics.model.body_mass[env.physics.model.name2id("usv", "body")] == 20.0
    assert isinstance(env, control.Environment)


def test_progress_rewards_follow_equations_6_and_8():
    oa = load("obstacle_avoidance", seed=4)
    oa.reset()
    y0 = oa.physics.usv_position()[1]
    ts = oa.step(2)
    assert ts.reward == pytest.approx(0.3 * (oa.physics.usv_position()[1] - y0) - 0.015)
    pp = load("path_planning", seed=4)
    pp.reset()
    d0 = to_goal(pp.physics)
    ts = pp.step(2)
    assert ts.reward == pytest.approx(0.5 * (d0 - to_goal(pp.physics)) - 0.005)


def _place(env, gap):
    """Put the vessel ``gap`` metres (centre distance) south of obstacle 0, far from others."""
    env.reset()
    physics = env.physics
    obstacles = np.array([[0.0, 0.0], [8.0, 8.0], [-8.0, 8.0]])
    traffic = env.task.traffic  # it holds where obstacles truly are; they hold position
    traffic.positions[0] = traffic.ends[0] = obstacles
    physics.place_obstacles([0], obstacles[None])
    place(physics, 0.0, -gap, math.pi / 2)


@pytest.mark.parametrize(("task", "penalty"), [("path_planning", -1.5),
                                                ("obstacle_avoidance", -2.0)])
def test_collision_and_near_miss_penalties(task, penalty):
    env = load(task, seed=0, terminate_on_collision=False)
    _place(env, 1.03)
    env.step(0)  # east, from rest heading north: the vessel turns nearly on the spot
    assert env.task.reward_terms == {"near_miss": -0.5}
    _place(env, 0.98)
    env.step(0)
    assert env.task.reward_terms == {"collision": penalty}
    assert env.task.flags.collided
    env.step(0)  # touching again or still: penalised once, when contact begins
    assert "collision" not in env.task.reward_terms


def test_leaving_the_arena_ends_the_episode_as_a_collision():
    env = load("goal_approaching", seed=0)
    env.reset()
    place(env.physics, 9.95, 0.0, 0.0)
    for _ in range(5):
        ts = env.step(0)
        if ts.last():
            break
    assert ts.last() and ts.discount == 0.0
    assert env.task.flags.left_arena and env.task.reward_terms == {"collision": -1.5}


@pytest.mark.parametrize("task", [t for _, t in suite.ALL_TASKS])
@pytest.mark.parametrize(("profile", "action_mode"), [("default", "discrete"),
                                                      ("paper", "course")])
def test_a_tasks_specs_are_known_without_building_it(task, profile, action_mode):
    from usv_mujoco.envs.registration import MAX_EPISODE_STEPS
    from usv_mujoco.suite.usv import task_spec

    spec = task_spec(task, profile, action_mode)
    env = suite.load("usv", task, task_kwargs={"profile": profile, "action_mode": action_mode})
    assert spec.observation_spec == env.observation_spec()
    assert spec.observation_keys == tuple(env.observation_spec())
    assert spec.action_spec == env.action_spec()
    assert spec.max_episode_steps == MAX_EPISODE_STEPS == round(env._step_limit)  # dm_control's
    assert spec.time_limit_s == pytest.approx(spec.max_episode_steps * env.control_timestep())


def test_an_unknown_task_or_action_mode_has_no_spec():
    from usv_mujoco.suite.usv import task_spec

    with pytest.raises(ValueError, match="unknown task 'sailing'; valid tasks: "):
        task_spec("sailing")
    with pytest.raises(ValueError, match=r"unknown action_mode 'rudder'; valid: "):
        task_spec("path_planning", action_mode="rudder")


def test_a_new_task_is_one_entry_of_the_task_table():
    """A throwaway task added to `suite.task_table.TASKS` alone (before anything reads it) is in the
    suite, among the Gymnasium ids and in evaluation."""
    import subprocess
    import sys

    script = (
        "from usv_mujoco.suite import task_table as tasks\n"
        "tasks.TASKS['calm_crossing'] = tasks.TaskEntry('calm_crossing', 'path_planning',\n"
        "    ('beyond_paper', 'main'), 'A throwaway task.', {'max_random_current': 0.1})\n"
        "from usv_mujoco import suite\n"
        "assert ('usv', 'calm_crossing') in suite.BEYOND_PAPER\n"
        "env = suite.load('usv', 'calm_crossing', task_kwargs={'random': 0})\n"
        "env.reset()\n"
        "assert env.task.core.scenes.max_random_current == 0.1\n"
        "import gymnasium, usv_mujoco.gym\n"
        "assert usv_mujoco.gym.ENV_IDS['USV/CalmCrossing-v0'] == 'calm_crossing'\n"
        "gymnasium.make('USV/CalmCrossing-v0').reset(seed=0)\n"
        "from usv_mujoco.experiments.runs import evaluation\n"
        "report, _ = evaluation.evaluate(['random'], episodes=1, seed=0, task='calm_crossing',\n"
        "                                workers=1)\n"
        "assert report.task == 'calm_crossing'\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
