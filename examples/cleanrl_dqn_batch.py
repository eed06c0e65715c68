"""DQN on the native batch, one file in CleanRL's style (its ``dqn.py``, on a vector env).

    pip install "usv-mujoco[gymnasium]"
    python examples/cleanrl_dqn_batch.py [--total-timesteps 50000] [--num-envs 16] [--seed 1]

Trains on ``gymnasium.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point")``:
the N environments step in one MuJoCo model per call. The id's observation is float32 (the
``Scaled`` ids), as a DQN written for Gymnasium's discrete-action envs expects, so the
float32 network and the replay buffer take it as it comes. The vector env resets an ended
environment on the next step (``AutoresetMode.NEXT_STEP``): that step's transition crosses
two episodes and is not stored. At the end the greedy policy plays ``--eval-episodes``
held-out episodes (environment i seeded ``--eval-seed + i``) and the script prints their
success rate.

The algorithm itself (the Q-network, the replay memory, the epsilon schedule and the training
loop, CleanRL's lines) is `agents.cleanrl_dqn`, which the baselines job
(``usv-mujoco baselines``) trains too; its learning settings are
`agents.cleanrl_dqn.Hyperparameters`, each a ``--flag`` here.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import random
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from agents import cleanrl_dqn
from agents.cleanrl_dqn import Hyperparameters


@dataclasses.dataclass
class Args:
    exp_name: str = Path(__file__).stem
    """the name of this experiment"""
    seed: int = 1
    """seed of the experiment (Python, numpy, torch, the environments, the action space)"""
    env_id: str = "usv_mujoco.gym:USV/PathPlanningScaled-v0"
    """the id of the environment (the module in it makes Gymnasium import the package)"""
    total_timesteps: int = 50_000
    """total environment steps of the experiment, over all environments"""
    num_envs: int = 16
    """the number of environments stepped together in the batch"""
    eval_episodes: int = 100
    """greedy episodes played at the end, one per environment of one batch"""
    eval_seed: int = 1_000_000
    """the seed of the first evaluation episode (held out: training seeds count from seed)"""


def field_helps(cls: type) -> dict[str, str]:
    """Each field's docstring (the string under it), as CleanRL's ``tyro`` reads them."""
    lines = inspect.getsource(cls).splitlines()
    helps, name = {}, None
    for line in map(str.strip, lines):
        if name and line.startswith('"""'):
            helps[name] = line.strip('"')
        name = line.split(":")[0] if ":" in line and not line.startswith('"') else None
    return helps


def parse_args() -> tuple[Args, Hyperparameters]:
    """`Args` and the DQN's `Hyperparameters` from the command line (``--total-timesteps
    1000``, ``--learning-rate 1e-3``, ...), each field's docstring its help, as CleanRL's
    ``tyro.cli(Args)`` gives (without tyro)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for cls in (Args, Hyperparameters):
        helps = field_helps(cls)
        for field in dataclasses.fields(cls):
            parser.add_argument("--" + field.name.replace("_", "-"), type=type(field.default),
                                default=field.default, help=helps[field.name])
    values = vars(parser.parse_args())
    args = Args(**{f.name: values[f.name] for f in dataclasses.fields(Args)})
    hyper = Hyperparameters(**{f.name: values[f.name] for f in dataclasses.fields(Hyperparameters)})
    if args.total_timesteps < args.num_envs or args.eval_episodes < 1:
        parser.error(f"--total-timesteps must be >= --num-envs ({args.num_envs}) and "
                     f"--eval-episodes >= 1, got {args.total_timesteps}, {args.eval_episodes}")
    return args, hyper


def greedy_success(q_network: cleanrl_dqn.QNetwork, args: Args) -> float:
    """Share of ``eval_episodes`` held-out episodes (one per environment) ended successfully."""
    envs = gym.make_vec(args.env_id, num_envs=args.eval_episodes,
                        vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=args.eval_seed)
    running = np.ones(args.eval_episodes, dtype=bool)
    success = np.zeros(args.eval_episodes, dtype=bool)
    while running.any():
        obs, _, terminations, truncations, infos = envs.step(q_network.greedy(obs))
        ended = running & (terminations | truncations)
        success[ended] = infos["is_success"][ended]
        running &= ~ended
    envs.close()
    return float(success.mean())


if __name__ == "__main__":
    args, hyper = parse_args()
    run_name = f"{args.env_id}__{args.exp_name}__{args.seed}__{int(time.time())}"

    # seeding (the learner seeds torch and its own numpy Generator from the same seed)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.backends.cudnn.deterministic = True

    # env setup: the native batch, and the last 100 episode returns in envs.return_queue
    envs = gym.wrappers.vector.RecordEpisodeStatistics(gym.make_vec(
        args.env_id, num_envs=args.num_envs, vectorization_mode="vector_entry_point"))
    assert isinstance(envs.single_action_space, gym.spaces.Discrete), "only discrete actions"
    start_time = time.time()
    iterations = args.total_timesteps // args.num_envs
    report_every = max(1, iterations // 10) * args.num_envs

    def report(global_step: int, q_network: cleanrl_dqn.QNetwork, epsilon: float) -> None:
        if global_step % report_every == 0:
            recent = np.mean(envs.return_queue) if envs.return_queue else float("nan")
            sps = int(global_step / (time.time() - start_time))
            print(f"global_step={global_step}, episodic_return(last 100)={recent:.3f}, "
                  f"epsilon={epsilon:.3f}, SPS={sps}")

    q_network = cleanrl_dqn.train(envs, hyper, args.total_timesteps, args.seed, report)
    envs.close()
    trained_s = time.time() - start_time
    rate = greedy_success(q_network, args)
    print(f"{run_name}: {iterations * args.num_envs} env steps in {trained_s:.0f} s; greedy "
          f"success {100 * rate:.1f}% on {args.eval_episodes} episodes seeded "
          f"{args.eval_seed}..")
