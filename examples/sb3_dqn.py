"""Train Stable-Baselines3's DQN on the main scene and report greedy success on held-out seeds.

    pip install "usv-mujoco[sb3]"
    python examples/sb3_dqn.py [--steps 50000] [--observation raw|scaled] [--eval-episodes 500]

Trains on ``gymnasium.make("usv_mujoco.gym:USV/PathPlanning-v0", observation=...)`` with the
settings in `DQN_SETTINGS`, then runs the greedy policy on ``--eval-episodes`` episodes seeded
``--eval-seed``, ``--eval-seed + 1``, ... and prints the success rate (``info["is_success"]``
at each episode's end) with its Wilson 95% interval. The settings, the budget and the default
observation were chosen on validation seeds 500000.. (``--eval-seed 500000``, three training
seeds each); the default evaluation seeds 1000000.. only gave the final figures.
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor

ENV_ID = "usv_mujoco.gym:USV/PathPlanning-v0"
"""The module in the id makes Gymnasium import it: nothing needs importing first."""


def learning_rate(progress_remaining: float) -> float:
    """5e-4 decaying linearly to 0 over training: the last policy is then a settled one."""
    return 5e-4 * progress_remaining


DQN_SETTINGS = {
    "learning_rate": learning_rate,
    "buffer_size": 100_000,
    "learning_starts": 2_000,
    "batch_size": 128,
    "target_update_interval": 1_000,
    "exploration_fraction": 0.3,
    "policy_kwargs": {"net_arch": [256, 256]},
}
"""SB3 DQN arguments that differ from its defaults (chosen on the validation seeds)."""


def train(steps: int, observation: str, seed: int) -> DQN:
    """DQN trained for ``steps`` environment steps from a seeded start."""
    env = Monitor(gymnasium.make(ENV_ID, observation=observation),
                  info_keywords=("is_success",))
    env.reset(seed=seed)
    model = DQN("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **DQN_SETTINGS)
    model.learn(total_timesteps=steps)
    return model


def greedy_success(model: DQN, observation: str, episodes: int, first_seed: int) -> float:
    """Share of ``episodes`` seeded episodes the greedy policy ends with ``is_success``."""
    env = gymnasium.make(ENV_ID, observation=observation)
    successes = 0
    for k in range(episodes):
        obs, _ = env.reset(seed=first_seed + k)
        terminated = truncated = False
        while not (terminated or truncated):
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
        successes += info["is_success"]
    return successes / episodes


def wilson(rate: float, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a success rate over ``n`` episodes."""
    centre = (rate + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(rate * (1 - rate) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50_000, help="training steps")
    parser.add_argument("--observation", choices=("raw", "scaled"), default="raw")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--eval-episodes", type=int, default=500)
    parser.add_argument("--eval-seed", type=int, default=1_000_000,
                        help="first held-out evaluation seed (validation: 500000)")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.eval_episodes < 1:
        parser.error("--steps and --eval-episodes must be >= 1")
    torch.set_num_threads(1)  # a small MLP: more threads only contend for the cores
    start = time.process_time()
    model = train(args.steps, args.observation, args.seed)
    trained = time.process_time() - start
    rate = greedy_success(model, args.observation, args.eval_episodes, args.eval_seed)
    low, high = wilson(rate, args.eval_episodes)
    print(f"DQN ({args.observation} observation, {args.steps} steps, {trained:.0f} s CPU): "
          f"greedy success {100 * rate:.1f}% [{100 * low:.1f}, {100 * high:.1f}] on "
          f"{args.eval_episodes} episodes seeded {args.eval_seed}..")


if __name__ == "__main__":
    main()
