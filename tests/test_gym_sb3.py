"""Stable-Baselines3 on the Gymnasium environments: its checker, Monitor, EvalCallback, spawned
workers and the DQN example."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3", reason="needs the sb3 extra: pip install usv-mujoco[sb3]")

import gymnasium  # noqa: E402
from stable_baselines3 import DQN  # noqa: E402
from stable_baselines3.common.callbacks import EvalCallback  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import SubprocVecEnv  # noqa: E402

import usv_mujoco.gym  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sb3_dqn.py"


@pytest.mark.parametrize("observation", ["raw", "scaled"])
@pytest.mark.parametrize("env_id", list(usv_mujoco.gym.ENV_IDS))
def test_sb3_check_env_passes_without_warnings(env_id, observation):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gymnasium.make(env_id, observation=observation), warn=True)
    assert not caught, [str(w.message) for w in caught]


def test_monitor_records_is_success():
    env = Monitor(gymnasium.make("USV/GoalApproaching-v0", max_episode_steps=20),
                  info_keywords=("is_success",))
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(2)
        done = terminated or truncated
    assert info["episode"]["is_success"] is False and info["episode"]["l"] == 20


def test_eval_callback_records_the_success_rate(tmp_path):
    env = gymnasium.make("USV/PathPlanning-v0", observation="scaled", max_episode_steps=30)
    model = DQN("MlpPolicy", env, learning_starts=100, device="cpu", seed=0)
    callback = EvalCallback(Monitor(gymnasium.make("USV/PathPlanning-v0", observation="scaled",
                                                   max_episode_steps=30)),
                            n_eval_episodes=3, eval_freq=5, log_path=str(tmp_path), verbose=0)
    model.learn(total_timesteps=5, callback=callback)
    successes = np.load(tmp_path / "evaluations.npz")["successes"]
    assert successes.shape == (1, 3) and successes.dtype == np.bool_


@pytest.mark.slow
@pytest.mark.parametrize("start_method", ["spawn", "forkserver"])
def test_spawned_workers_find_the_module_qualified_ids(start_method):
    envs = make_vec_env("usv_mujoco.gym:USV/PathPlanning-v0", n_envs=2, seed=0,
                        vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": start_method},
                        env_kwargs={"observation": "scaled"})
    try:
        obs = envs.reset()
        assert obs.shape == (2, 31) and obs.dtype == np.float32
        _, _, _, infos = envs.step(np.array([2, 2]))
        assert all("is_success" in info for info in infos)
        assert envs.get_attr("spec")[0].max_episode_steps == 300
    finally:
        envs.close()


@pytest.mark.slow
def test_the_dqn_example_trains_and_evaluates_on_a_tiny_budget():
    out = subprocess.run([sys.executable, str(EXAMPLE), "--steps", "2500", "--eval-episodes", "3",
                          "--observation", "scaled"],
                         capture_output=True, text=True, check=True, timeout=300)
    match = re.search(r"DQN \(scaled observation, 2500 steps, \d+ s CPU\): greedy success "
                      r"(\d+\.\d)% \[(\d+\.\d), (\d+\.\d)\] on 3 episodes seeded 1000000\.\.",
                      out.stdout)
    assert match, out.stdout + out.stderr
    rate, low, high = (float(x) for x in match.groups())
    assert rate in (0.0, 33.3, 66.7, 100.0) and low <= rate <= high
