"""The SB3 adapter of the batch: DummyVecEnv's behaviour step for step, SB3's wrappers and
learners on it, its attributes, rendering and the make_vec_env-style helper."""

from __future__ import annotations

import importlib
import sys

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3", reason="needs the sb3 extra: pip install usv-mujoco[sb3]")

from gymnasium.error import ResetNeeded  # noqa: E402
from stable_baselines3 import DQN, PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import (  # noqa: E402
    DummyVecEnv,
    VecCheckNan,
    VecMonitor,
    VecNormalize,
)

import usv_mujoco.gym  # noqa: E402
from usv_mujoco.envs.sb3 import BatchVecEnv, make_batch_vec_env  # noqa: E402

N = 4
ALL_IDS = [*usv_mujoco.gym.ENV_IDS, *usv_mujoco.gym.SCALED_ENV_IDS]


def dummy(env_id: str, num_envs: int = N, **kwargs) -> DummyVecEnv:
    return DummyVecEnv([lambda: gymnasium.make(env_id, **kwargs) for _ in range(num_envs)])


def assert_same_info(info_a: dict, info_d: dict) -> None:
    """The same keys and value types; floats (clearance, path length: sums the batch rounds
    in its own order) to 1e-9, the rest exactly."""
    assert info_a.keys() == info_d.keys()
    for key, value in info_a.items():
        assert type(value) is type(info_d[key]), key
        if isinstance(value, float):
            assert value == pytest.approx(info_d[key], rel=0, abs=1e-9), key
        else:
            assert value == info_d[key], key


def assert_same_step(adapter_out, dummy_out) -> None:
    """Observations to 1e-9 with the same dtype; rewards and dones exactly; infos as
    `assert_same_info`."""
    (obs_a, rew_a, done_a, infos_a), (obs_d, rew_d, done_d, infos_d) = adapter_out, dummy_out
    assert obs_a.dtype == obs_d.dtype and obs_a.shape == obs_d.shape
    np.testing.assert_allclose(obs_a, obs_d, rtol=0, atol=1e-9)
    assert rew_a.dtype == rew_d.dtype == np.float32 and np.array_equal(rew_a, rew_d)
    assert done_a.dtype == done_d.dtype == np.bool_ and np.array_equal(done_a, done_d)
    for info_a, info_d in zip(infos_a, infos_d, strict=True):
        info_a, info_d = dict(info_a), dict(info_d)
        last_a, last_d = info_a.pop("terminal_observation", None), info_d.pop(
            "terminal_observation", None)
        assert (last_a is None) == (last_d is None)
        if last_a is not None:
            assert last_a.dtype == last_d.dtype
            np.testing.assert_allclose(last_a, last_d, rtol=0, atol=1e-9)
        assert_same_info(info_a, info_d)


def run_side_by_side(adapter, reference, seed: int, steps: int, actions) -> dict[str, int]:
    """Seed both, then step both with ``actions(t)``, resetting both unseeded halfway; how many
    episodes ended terminated and truncated."""
    ends = {"terminated": 0, "truncated": 0}
    for env in (adapter, reference):
        env.seed(seed)
    for phase in range(2):
        np.testing.assert_allclose(adapter.reset(), reference.reset(), rtol=0, atol=1e-9)
        for t in range(phase * steps, (phase + 1) * steps):
            for info_a, info_d in zip(adapter.reset_infos, reference.reset_infos, strict=True):
                assert_same_info(info_a, info_d)
            out = adapter.step(actions(t))
            assert_same_step(out, reference.step(actions(t)))
            for done, info in zip(out[2], out[3], strict=True):
                if done:
                    ends["truncated" if info["TimeLimit.truncated"] else "terminated"] += 1
    return ends


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_sub_env_i_is_dummy_vec_env_of_the_single_env_step_for_step(env_id):
    kwargs = {"max_episode_steps": 45}
    adapter, reference = BatchVecEnv(env_id, N, **kwargs), dummy(env_id, **kwargs)
    assert adapter.observation_space == reference.observation_space
    assert adapter.action_space == reference.action_space
    rng = np.random.default_rng(0)
    northward = rng.choice([1, 2, 2, 3], size=(200, N))  # towards the goal and the obstacles
    ends = run_side_by_side(adapter, reference, seed=40, steps=100, actions=lambda t: northward[t])
    assert ends["terminated"] and ends["truncated"], ends


def test_course_actions_match_dummy_vec_env():
    kwargs = {"max_episode_steps": 25, "action_mode": "course"}
    adapter = BatchVecEnv("USV/PathPlanning-v0", N, **kwargs)
    reference = dummy("USV/PathPlanning-v0", **kwargs)
    courses = np.random.default_rng(1).uniform(0.5, 2.6, size=(60, N, 1))
    run_side_by_side(adapter, reference, seed=3, steps=30, actions=lambda t: courses[t])


def test_seeded_resets_repeat_and_unseeded_ones_continue_the_streams():
    env = BatchVecEnv("USV/PathPlanning-v0", N)
    assert env.seed(11) == [11, 12, 13, 14]
    first = env.reset()
    second = env.reset()
    env.seed(11)
    np.testing.assert_array_equal(env.reset(), first)
    assert not np.array_equal(first, second)
    assert len({row.tobytes() for row in first}) == N  # every environment its own scene


# -- SB3's wrappers and learners -------------------------------------------------------------
def test_sb3s_vec_env_wrappers_wrap_it_and_run():
    env = VecNormalize(VecMonitor(VecCheckNan(BatchVecEnv("USV/GoalApproaching-v0", N,
                                                          max_episode_steps=10),
                                              raise_exception=True)))
    env.seed(0)
    obs = env.reset()
    assert obs.shape == (N, 13)
    episodes = []
    for _ in range(12):
        obs, rewards, dones, infos = env.step(np.full(N, 2))
        episodes += [info["episode"] for info, done in zip(infos, dones, strict=True) if done]
    assert len(episodes) >= N and all(ep["l"] <= 10 for ep in episodes)
    assert np.isfinite(obs).all() and np.abs(obs).max() <= env.clip_obs
    env.close()


def test_ppo_and_dqn_learn_on_it():
    env = make_batch_vec_env("USV/PathPlanningScaled-v0", n_envs=N, seed=0,
                             env_kwargs={"max_episode_steps": 10})
    ppo = PPO("MlpPolicy", env, n_steps=8, batch_size=16, n_epochs=1, device="cpu", seed=0)
    ppo.learn(total_timesteps=2 * 8 * N)
    assert ppo.num_timesteps == 2 * 8 * N and ppo.ep_info_buffer  # VecMonitor's episodes
    dqn = DQN("MlpPolicy", env, learning_starts=8, train_freq=1, buffer_size=1000, device="cpu",
              seed=0)
    dqn.learn(total_timesteps=40)
    assert dqn.num_timesteps >= 40 and dqn.replay_buffer.observations.dtype == np.float32
    assert dqn.predict(env.reset(), deterministic=True)[0].shape == (N,)


# -- attributes, methods, errors -------------------------------------------------------------
def test_get_attr_env_method_and_env_is_wrapped_answer_what_the_batch_shares():
    env = BatchVecEnv("usv_mujoco.gym:USV/PathPlanningScaled-v0", N, max_episode_steps=50)
    single = gymnasium.make("USV/PathPlanningScaled-v0", max_episode_steps=50)
    spec = env.get_attr("spec", indices=2)[0]
    assert spec.id == "USV/PathPlanningScaled-v0" and spec.max_episode_steps == 50
    assert env.get_attr("observation") == ["scaled"] * N
    assert env.get_attr("render_mode", [0, 3]) == [None, None]
    assert env.get_attr("observation_space")[0] == single.observation_space
    assert env.has_attr("task_name") and not env.has_attr("np_random")
    assert env.env_method("observation_slices", indices=1) == [
        single.unwrapped.observation_slices()]
    obs = env.reset()
    parts = env.env_method("unflatten_observation", obs[0], indices=0)[0]
    assert parts.keys() == single.unwrapped.unflatten_observation(obs[0]).keys()
    assert env.env_is_wrapped(gymnasium.wrappers.TimeLimit) == [False] * N
    with pytest.raises(AttributeError, match=r"no per-environment attribute 'np_random'; valid: "
                                             r"\['action_space'"):
        env.get_attr("np_random")
    with pytest.raises(AttributeError, match=r"no per-environment method 'seed'; valid: "):
        env.env_method("seed", 0)
    with pytest.raises(ValueError, match=r"cannot set 'current': .* valid: none"):
        env.set_attr("current", (0.1, 0.0))
    with pytest.raises(ValueError, match=r"indices \[4\] out of range; valid: 0..3"):
        env.get_attr("spec", indices=[0, 4])


def test_bad_arguments_and_calls_are_refused_by_name():
    with pytest.raises(ValueError, match=r"unknown env_id 'CartPole-v1'; valid: \['USV/"):
        BatchVecEnv("CartPole-v1", N)
    with pytest.raises(ValueError, match=r"unknown render_mode 'human'; valid: \[None, "):
        BatchVecEnv("USV/PathPlanning-v0", N, render_mode="human")
    with pytest.raises(ValueError, match=r"render_env must be an environment index in \[0, 4\), "
                                         r"got 4"):
        BatchVecEnv("USV/PathPlanning-v0", N, render_mode="rgb_array", render_env=4)
    with pytest.raises(ValueError, match=r"max_episode_steps must be an integer >= 1"):
        BatchVecEnv("USV/PathPlanning-v0", N, max_episode_steps=0)
    with pytest.raises(ValueError, match=r"unknown task_kwargs \['noise'\]"):
        BatchVecEnv("USV/PathPlanning-v0", N, noise=1.0)
    env = BatchVecEnv("USV/PathPlanning-v0", N)
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(N, dtype=np.int64))
    env.set_options({"anything": 1})
    with pytest.raises(ValueError, match=r"unknown reset options .*; valid: none"):
        env.reset()
    env.set_options(None)
    env.reset()
    with pytest.raises(ValueError, match=r"actions \[7\] out of range; valid actions: 0..4"):
        env.step(np.array([0, 1, 7, 2]))
    with pytest.raises(ValueError, match=r"renders only with render_mode='rgb_array'"):
        env.get_images()


def test_import_without_sb3_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    monkeypatch.setitem(sys.modules, "stable_baselines3.common.vec_env", None)
    monkeypatch.delitem(sys.modules, "usv_mujoco.envs.sb3")
    with pytest.raises(ImportError, match=r"pip install usv-mujoco\[sb3\]"):
        importlib.import_module("usv_mujoco.envs.sb3")


# -- rendering and the helper ----------------------------------------------------------------
def test_render_is_the_frame_of_environment_render_env(render_failure):
    if render_failure is not None:
        pytest.skip(render_failure)
    kwargs = {"max_episode_steps": 12, "render_mode": "rgb_array", "width": 48, "height": 48}
    env = BatchVecEnv("USV/PathPlanning-v0", 3, render_env=1, **kwargs)
    single = gymnasium.make("USV/PathPlanning-v0", **kwargs)
    env.seed(20)
    env.reset()
    single.reset(seed=21)
    for t in range(16):  # across the restart after 12 steps
        frame = env.render()
        assert frame.shape == (48, 48, 3) and np.array_equal(frame, single.render()), t
        env.step(np.array([2, t % 5, 2]))
        if any(single.step(t % 5)[2:4]):
            single.reset()
    assert np.array_equal(env.env_method("render", indices=1)[0], single.render())
    env.close()


def test_make_batch_vec_env_is_make_vec_env_on_the_batch(tmp_path):
    kwargs = {"max_episode_steps": 5}
    env = make_batch_vec_env("USV/GoalApproaching-v0", n_envs=N, seed=4, env_kwargs=kwargs,
                             monitor_dir=str(tmp_path), monitor_kwargs={
                                 "info_keywords": ("is_success",)})
    reference = make_vec_env("USV/GoalApproaching-v0", n_envs=N, seed=4, env_kwargs=kwargs)
    assert isinstance(env, VecMonitor) and isinstance(env.unwrapped, BatchVecEnv)
    np.testing.assert_allclose(env.reset(), reference.reset(), rtol=0, atol=1e-9)
    assert np.array_equal([env.action_space.sample() for _ in range(5)],
                          [reference.envs[0].action_space.sample() for _ in range(5)])
    for _ in range(5):
        _, _, dones, infos = env.step(np.full(N, 2))
    assert dones.all() and all(info["episode"]["l"] == 5 for info in infos)
    lines = (tmp_path / "monitor.csv").read_text().splitlines()
    assert '"env_id": "USV/GoalApproaching-v0"' in lines[0]
    assert lines[1] == "r,l,t,is_success" and len(lines) == 2 + N


def test_bad_indices_step_wait_out_of_turn_and_bad_seeds_are_refused_at_once():
    """Issue 33, item 12: each one ValueError naming what is accepted, the state unchanged."""
    env = BatchVecEnv("USV/PathPlanning-v0", 2)
    for indices in ("a", 1.5, [0, "b"], [True], True):
        with pytest.raises(ValueError, match="indices must be None"):
            env.get_attr("render_mode", indices=indices)
    assert env.get_attr("render_mode", indices=np.int64(1)) == [None]
    with pytest.raises(ResetNeeded, match="call reset"):
        env.step_wait()
    env.reset()
    with pytest.raises(ValueError, match="call step_async"):
        env.step_wait()  # no step_async first
    env.step_async(np.zeros(2, dtype=np.int64))
    env.step_wait()
    with pytest.raises(ValueError, match="call step_async"):
        env.step_wait()  # twice
    for seed in (1.5, -1, True, "3"):
        with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
            env.seed(seed)
    assert env.seed(np.int64(4)) == [4, 5]
    env.close()


def test_threads_pass_through_env_kwargs_and_change_no_number():
    one = make_batch_vec_env("USV/PathPlanning-v0", n_envs=4, seed=3, env_kwargs={"threads": 1})
    two = make_batch_vec_env("USV/PathPlanning-v0", n_envs=4, seed=3, env_kwargs={"threads": 2})
    assert (one.venv._batch.threads, two.venv._batch.threads) == (1, 2)
    a, b = one.reset(), two.reset()
    for step in range(20):
        np.testing.assert_array_equal(a, b)
        actions = np.full(4, step % 5)
        a, *_ = one.step(actions)
        b, *_ = two.step(actions)
