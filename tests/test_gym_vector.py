"""The native vector environment: Gymnasium's vector API, seeding, autoreset and equivalence
with ``gymnasium.make`` and ``SyncVectorEnv`` step for step."""

from __future__ import annotations

import copy
import pickle
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.error import ResetNeeded  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

import usv_mujoco.gym  # noqa: E402
from usv_mujoco.envs.vector import USVVectorEnv  # noqa: E402

N = 4
CLEANRL_EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "cleanrl_dqn_batch.py"


def make_vec(env_id="USV/PathPlanning-v0", num_envs=N, **kwargs) -> USVVectorEnv:
    return gymnasium.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                              **kwargs)


def close(a, b, atol=1e-9) -> bool:
    """Equal to ``atol`` (floats; NaN equal to NaN), exactly otherwise, with equal dtypes."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if a.dtype.kind == "f":
        return bool(np.allclose(a, b, rtol=0, atol=atol, equal_nan=True))
    return bool(np.array_equal(a, b))


def same_info(a: dict, b: dict, atol=1e-9) -> bool:
    return a.keys() == b.keys() and all(close(a[k], b[k], atol) for k in a)


@pytest.mark.parametrize("env_id", list(usv_mujoco.gym.ENV_IDS))
def test_make_vec_gives_the_native_vector_env_with_gymnasiums_api(env_id):
    env = make_vec(env_id)
    single = gymnasium.make(env_id)
    assert isinstance(env, USVVectorEnv) and isinstance(env, gymnasium.vector.VectorEnv)
    assert gymnasium.make_vec(env_id, num_envs=2).__class__ is USVVectorEnv  # the default mode
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert env.num_envs == N and env.max_episode_steps == 300
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space == gymnasium.spaces.Discrete(5)
    assert env.observation_space.shape == (N, *single.observation_space.shape)
    assert env.action_space == gymnasium.spaces.MultiDiscrete([5] * N)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    result = env.step(env.action_space.sample())
    assert result[0] in env.observation_space
    assert [r.dtype for r in result[1:4]] == [np.float64, np.bool_, np.bool_]
    assert env.spec.id == env_id


def test_the_scaled_ids_make_float32_vector_envs():
    env = make_vec("USV/PathPlanningScaled-v0")
    assert env.observation == "scaled" and env.single_observation_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs in env.observation_space


def run_side_by_side(envs: list, seed: int, steps: int, action_seed: int = 0):
    """Step every vector env with the same random, mostly northward actions (towards the goal
    and the obstacles, so that episodes end both ways); their results, per step."""
    results = [[env.reset(seed=seed)] for env in envs]
    rng = np.random.default_rng(action_seed)
    for _ in range(steps):
        actions = rng.choice([1, 2, 2, 3], N)
        for env, out in zip(envs, results, strict=True):
            out.append(env.step(actions))
    return results


@pytest.mark.parametrize("observation", ["raw", "scaled"])
@pytest.mark.parametrize("env_id", ["USV/PathPlanning-v0", "USV/PathPlanningNoisy-v0",
                                    "USV/ObstacleAvoidance-v0"])
def test_sub_env_i_is_gymnasium_make_and_sync_vector_env_step_for_step(env_id, observation):
    kwargs = {"observation": observation, "max_episode_steps": 45}
    native = make_vec(env_id, **kwargs)
    sync = gymnasium.make_vec(env_id, num_envs=N, vectorization_mode="sync", **kwargs)
    manual = SyncVectorEnv([lambda: gymnasium.make(env_id, **kwargs)] * N)
    assert isinstance(sync, SyncVectorEnv)
    a, b, c = run_side_by_side([native, sync, manual], seed=40, steps=200)
    ends = {"terminated": 0, "truncated": 0}
    atol = 1e-9 if observation == "raw" else 1e-6  # float32 rounding of 1e-9 differences
    for (obs_a, info_a), (obs_b, info_b), (obs_c, info_c) in zip(a[:1], b[:1], c[:1],
                                                                 strict=True):
        assert close(obs_a, obs_b, atol) and close(obs_b, obs_c, 0) and same_info(info_b, info_c)
        assert same_info(info_a, info_b)
    for step_a, step_b, step_c in zip(a[1:], b[1:], c[1:], strict=True):
        obs_a, reward_a, term_a, trunc_a, info_a = step_a
        assert close(obs_a, step_b[0], atol) and close(reward_a, step_b[1])
        assert np.array_equal(term_a, step_b[2]) and np.array_equal(trunc_a, step_b[3])
        assert same_info(info_a, step_b[4])
        assert all(close(x, y, 0) for x, y in zip(step_b[:4], step_c[:4], strict=True))
        assert same_info(step_b[4], step_c[4], 0)
        ends["terminated"] += int(term_a.sum())
        ends["truncated"] += int((trunc_a & ~term_a).sum())
    assert ends["terminated"] >= 2 and ends["truncated"] >= 2, ends  # both kinds, autoreset


def test_seeds_are_s_plus_i_or_one_each():
    env = make_vec()
    obs, _ = env.reset(seed=10)
    for i in range(N):
        single, _ = gymnasium.make("USV/PathPlanning-v0").reset(seed=10 + i)
        assert close(obs[i], single)
    listed, _ = env.reset(seed=[13, 12, 11, 10])
    assert close(listed[::-1], obs)
    unseeded, _ = env.reset()
    assert not np.array_equal(unseeded, obs)
    with pytest.raises(ValueError, match="num_envs=4 seeds, got 2"):
        env.reset(seed=[1, 2])


def test_autoreset_is_next_step_and_ignores_that_action():
    env = make_vec(max_episode_steps=3)
    env.reset(seed=0)
    for _ in range(2):
        _, _, terminated, truncated, _ = env.step(np.full(N, 2))
        assert not (terminated | truncated).any()
    _, _, terminated, truncated, info = env.step(np.full(N, 2))
    assert truncated.all() and not terminated.any() and (info["steps"] == 3).all()
    first, reward, terminated, truncated, info = env.step(np.array([0, 1, 3, 4]))
    assert (reward == 0).all() and not (terminated | truncated).any()
    assert (info["steps"] == 0).all() and not info["is_success"].any()
    fresh = make_vec(max_episode_steps=3)
    fresh.reset(seed=0)
    [fresh.step(np.full(N, 2)) for _ in range(3)]
    restarted, _ = fresh.reset()  # the autoreset draws what an unseeded reset would
    assert close(first, restarted, 0)


def test_info_is_gymnasiums_vector_form_with_is_success():
    env = make_vec("USV/GoalApproaching-v0")
    _, info = env.reset(seed=0)
    keys = [k for k in info if not k.startswith("_")]
    assert keys[0] == "is_success" and "reward_progress" in keys
    for key in keys:
        assert info[key].shape == (N,) and info[f"_{key}"].dtype == np.bool_
        assert info[f"_{key}"].all()
    assert info["is_success"].dtype == np.bool_ and info["steps"].dtype == np.int64
    successes = np.zeros(N, dtype=bool)
    obs, _ = env.reset(seed=0)
    goal = env.unwrapped.batch.core.goals
    for _ in range(150):
        own = env.unwrapped.batch.core.own_history[:, -1]
        bearing = np.arctan2(*(goal - own)[:, ::-1].T)
        actions = np.clip(np.round(bearing / (np.pi / 4)), 0, 4).astype(int)
        _, _, terminated, _, info = env.step(actions)
        successes |= info["is_success"]
        assert not (info["is_success"] & ~terminated).any()  # only on the ending step
    assert successes.any()


@pytest.mark.parametrize("actions", [np.array([0, 1, 5, 2]), np.array([0, 1, 2]),
                                     np.array([0.0, 1.0, 2.0, 3.0]), np.array([[0, 1, 2, 3]])])
def test_bad_actions_raise_and_change_nothing(actions):
    env, reference = make_vec(), make_vec()
    env.reset(seed=3)
    reference.reset(seed=3)
    with pytest.raises(ValueError, match="actions"):
        env.step(actions)
    good = np.array([2, 2, 1, 3])
    a, b = env.step(good), reference.step(good)
    assert all(close(x, y, 0) for x, y in zip(a[:4], b[:4], strict=True))


def test_arguments_are_checked():
    with pytest.raises(ResetNeeded):
        make_vec().step(np.zeros(N, dtype=int))
    with pytest.raises(ValueError, match=r"render_mode 'rgb_array'; valid: \[None\]"):
        make_vec(render_mode="rgb_array")
    with pytest.raises(ValueError, match="max_episode_steps must be an integer"):
        make_vec(max_episode_steps=0)
    with pytest.raises(ValueError, match="time_limit=2 .*max_episode_steps"):
        make_vec(time_limit=2)
    with pytest.raises(ValueError, match="unknown observation"):
        make_vec(observation="pixels")
    env = make_vec()
    with pytest.raises(ValueError, match="reset options"):
        env.reset(options={"reset_mask": np.ones(N, dtype=bool)})
    with pytest.raises(NotImplementedError, match="does not render"):
        env.render()


def test_course_actions_and_unlimited_episodes():
    env = make_vec(action_mode="course", max_episode_steps=None)
    assert env.single_action_space == gymnasium.spaces.Box(-np.pi, np.pi, (1,), np.float64)
    env.reset(seed=0)
    _, _, terminated, truncated, _ = env.step(np.full((N, 1), np.pi / 2))
    assert not truncated.any()
    with pytest.raises(ValueError, match=r"\[-pi, pi\]"):
        env.step(np.full((N, 1), 4.0))


def test_copies_continue_exactly_as_the_original():
    env = make_vec("USV/PathPlanningNoisy-v0", max_episode_steps=40)
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    [env.step(rng.integers(0, 5, N)) for _ in range(15)]
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    actions = rng.integers(0, 5, (120, N))
    expected = [env.step(a) for a in actions]
    assert sum(int((r[2] | r[3]).sum()) for r in expected) >= 4
    for twin in twins:
        for a, want in zip(actions, expected, strict=True):
            got = twin.step(a)
            assert all(close(x, y, 0) for x, y in zip(got[:4], want[:4], strict=True))
            assert same_info(got[4], want[4], 0)


@pytest.mark.parametrize(("seed", "got"), [
    ([9, -1, 2, 3], "got -1 for environment 1"), (1.5, "got 1.5"), ("a", "got 'a'"),
    ([True, 1, 2, 3], "got True for environment 0"), (-2, "got -2"), ({1, 2, 3, 4}, "got {"),
    (np.bool_(True), r"got (np\.)?True"), ([1, 2], "got 2"), ([0, 1, 2, 3.0], "got 3.0 for env"),
])
def test_a_bad_reset_seed_is_refused_before_any_environment_is_reseeded(seed, got):
    env, twin = make_vec(), make_vec()
    env.reset(seed=[5, 6, 7, 8])
    twin.reset(seed=[5, 6, 7, 8])
    with pytest.raises(ValueError, match=r"seed must be None, an integer >= 0 \(environment i is "
                                         r"seeded seed \+ i\) or a list of integers >= 0 or None, "
                                         rf"one per environment: num_envs=4 seeds, {got}"):
        env.reset(seed=seed)
    assert close(env.reset()[0], twin.reset()[0])  # every stream as it was


def test_numpy_integers_seed_as_python_integers_do():
    env = make_vec()
    plain, _ = env.reset(seed=5)
    assert close(env.reset(seed=np.int64(5))[0], plain)
    assert close(env.reset(seed=np.arange(5, 9))[0], plain)
    assert close(env.reset(seed=(np.uint32(5), 6, 7, 8))[0], plain)
    assert close(env.reset(seed=[5, None, 7, None])[0][::2], plain[::2])


@pytest.mark.slow
def test_the_cleanrl_style_dqn_example_trains_on_the_batch_on_a_tiny_budget():
    out = subprocess.run([sys.executable, str(CLEANRL_EXAMPLE), "--total-timesteps", "640",
                          "--num-envs", "8", "--learning-starts", "160", "--buffer-size", "1000",
                          "--eval-episodes", "4"],
                         capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.count("global_step=") == 10, out.stdout
    match = re.search(r"__cleanrl_dqn_batch__1__\d+: 640 env steps in \d+ s; greedy success "
                      r"(\d+\.\d)% on 4 episodes seeded 1000000\.\.", out.stdout)
    assert match, out.stdout + out.stderr
    assert float(match.group(1)) in (0.0, 25.0, 50.0, 75.0, 100.0)


def test_threads_pass_through_to_the_batch_and_change_no_number():
    one, three = make_vec(threads=1), make_vec(threads=3)
    assert (one.unwrapped.batch.threads, three.unwrapped.batch.threads) == (1, 3)
    a, _ = one.reset(seed=5)
    b, _ = three.reset(seed=5)
    for step in range(20):
        np.testing.assert_array_equal(a, b)
        actions = np.full(N, step % 5)
        a, *_ = one.step(actions)
        b, *_ = three.step(actions)
