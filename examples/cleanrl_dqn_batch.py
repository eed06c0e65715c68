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
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import random
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn, optim


@dataclasses.dataclass
class Args:
    exp_name: str = Path(__file__).stem
    """the name of this experiment"""
    seed: int = 1
    """seed of the experiment (Python, numpy, torch, the environments, the action space)"""
    torch_deterministic: bool = True
    """if toggled, `torch.backends.cudnn.deterministic=True`"""
    cuda: bool = False
    """if toggled, cuda is used when available (a small MLP: the CPU is as fast here)"""

    env_id: str = "usv_mujoco.gym:USV/PathPlanningScaled-v0"
    """the id of the environment (the module in it makes Gymnasium import the package)"""
    total_timesteps: int = 50_000
    """total environment steps of the experiment, over all environments"""
    learning_rate: float = 5e-4
    """the learning rate of the optimizer"""
    num_envs: int = 16
    """the number of environments stepped together in the batch"""
    buffer_size: int = 100_000
    """the replay memory buffer size"""
    gamma: float = 0.99
    """the discount factor gamma"""
    tau: float = 1.0
    """the target network update rate (1: copy)"""
    target_network_frequency: int = 1_000
    """environment steps between two target network updates"""
    batch_size: int = 128
    """the batch size of sample from the replay memory"""
    start_e: float = 1.0
    """the starting epsilon for exploration"""
    end_e: float = 0.05
    """the ending epsilon for exploration"""
    exploration_fraction: float = 0.3
    """the fraction of `total_timesteps` it takes from start_e to go end_e"""
    learning_starts: int = 2_000
    """environment steps before learning starts"""
    train_frequency: int = 4
    """environment steps per gradient step (each batch step makes num_envs of them)"""
    eval_episodes: int = 100
    """greedy episodes played at the end, one per environment of one batch"""
    eval_seed: int = 1_000_000
    """the seed of the first evaluation episode (held out: training seeds count from seed)"""


def parse_args() -> Args:
    """`Args` from the command line (``--total-timesteps 1000``, ``--no-cuda``, ...), each
    field's docstring its help, as CleanRL's ``tyro.cli(Args)`` gives (without tyro)."""
    tree = ast.parse(Path(__file__).read_text(encoding="utf-8"))
    body = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Args").body
    helps = {node.target.id: doc.value.value for node, doc in zip(body, body[1:], strict=False)
             if isinstance(node, ast.AnnAssign) and isinstance(doc, ast.Expr)}
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for field in dataclasses.fields(Args):
        flag = "--" + field.name.replace("_", "-")
        if field.type == "bool":
            parser.add_argument(flag, action=argparse.BooleanOptionalAction,
                                default=field.default, help=helps[field.name])
        else:
            parser.add_argument(flag, type=type(field.default), default=field.default,
                                help=helps[field.name])
    args = Args(**vars(parser.parse_args()))
    if args.total_timesteps < args.num_envs or args.eval_episodes < 1:
        parser.error(f"--total-timesteps must be >= --num-envs ({args.num_envs}) and "
                     f"--eval-episodes >= 1, got {args.total_timesteps}, {args.eval_episodes}")
    return args


class QNetwork(nn.Module):
    """Q values of the discrete actions: a 256 x 256 MLP."""

    def __init__(self, envs: gym.vector.VectorEnv) -> None:
        super().__init__()
        self.network = nn.Sequential(
            nn.Linear(int(np.prod(envs.single_observation_space.shape)), 256),
            nn.ReLU(),
            nn.Linear(256, 256),
            nn.ReLU(),
            nn.Linear(256, int(envs.single_action_space.n)),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.network(x)


def linear_schedule(start_e: float, end_e: float, duration: int, t: int) -> float:
    """Epsilon at step ``t``: from ``start_e`` linearly to ``end_e`` over ``duration`` steps."""
    slope = (end_e - start_e) / duration
    return max(slope * t + start_e, end_e)


class ReplayBuffer:
    """A ring buffer of transitions, observations in the space's own dtype (float32 here)."""

    def __init__(self, size: int, observation_space: gym.spaces.Box) -> None:
        shape, dtype = observation_space.shape, observation_space.dtype
        self.obs, self.next_obs = np.zeros((size, *shape), dtype), np.zeros((size, *shape), dtype)
        self.actions = np.zeros(size, np.int64)
        self.rewards, self.dones = np.zeros(size, np.float32), np.zeros(size, np.float32)
        self.size, self.count = size, 0

    def add(self, obs, next_obs, actions, rewards, terminations) -> None:
        """Store a batch of transitions (truncation is not an end: it bootstraps)."""
        rows = np.arange(self.count, self.count + len(obs)) % self.size
        self.obs[rows], self.next_obs[rows], self.actions[rows] = obs, next_obs, actions
        self.rewards[rows], self.dones[rows] = rewards, terminations
        self.count += len(obs)

    def sample(self, batch_size: int, rng: np.random.Generator, device: torch.device):
        rows = rng.integers(min(self.count, self.size), size=batch_size)
        return tuple(torch.as_tensor(a[rows], device=device) for a in (
            self.obs, self.actions, self.rewards, self.next_obs, self.dones))


def greedy_success(q_network: QNetwork, args: Args, device: torch.device) -> float:
    """Share of ``eval_episodes`` held-out episodes (one per environment) ended successfully."""
    envs = gym.make_vec(args.env_id, num_envs=args.eval_episodes,
                        vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=args.eval_seed)
    running = np.ones(args.eval_episodes, dtype=bool)
    success = np.zeros(args.eval_episodes, dtype=bool)
    while running.any():
        with torch.no_grad():
            actions = q_network(torch.as_tensor(obs, device=device)).argmax(dim=1).cpu().numpy()
        obs, _, terminations, truncations, infos = envs.step(actions)
        ended = running & (terminations | truncations)
        success[ended] = infos["is_success"][ended]
        running &= ~ended
    envs.close()
    return float(success.mean())


if __name__ == "__main__":
    args = parse_args()
    run_name = f"{args.env_id}__{args.exp_name}__{args.seed}__{int(time.time())}"

    # seeding
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    torch.set_num_threads(1)  # a small MLP: more threads only contend with the simulator
    rng = np.random.default_rng(args.seed)
    device = torch.device("cuda" if torch.cuda.is_available() and args.cuda else "cpu")

    # env setup: the native batch, and episode returns and lengths in infos["episode"]
    envs = gym.wrappers.vector.RecordEpisodeStatistics(gym.make_vec(
        args.env_id, num_envs=args.num_envs, vectorization_mode="vector_entry_point"))
    assert isinstance(envs.single_action_space, gym.spaces.Discrete), "only discrete actions"

    q_network = QNetwork(envs).to(device)
    optimizer = optim.Adam(q_network.parameters(), lr=args.learning_rate)
    target_network = QNetwork(envs).to(device)
    target_network.load_state_dict(q_network.state_dict())
    rb = ReplayBuffer(args.buffer_size, envs.single_observation_space)
    start_time = time.time()

    obs, _ = envs.reset(seed=args.seed)
    envs.action_space.seed(args.seed)
    autoreset = np.zeros(args.num_envs, dtype=bool)  # these envs restart on this step
    returns: list[float] = []
    iterations = args.total_timesteps // args.num_envs
    for iteration in range(iterations):
        global_step = iteration * args.num_envs
        # epsilon-greedy actions
        epsilon = linear_schedule(args.start_e, args.end_e,
                                  int(args.exploration_fraction * args.total_timesteps),
                                  global_step)
        with torch.no_grad():
            greedy = q_network(torch.as_tensor(obs, device=device)).argmax(dim=1).cpu().numpy()
        explore = rng.random(args.num_envs) < epsilon
        actions = np.where(explore, envs.action_space.sample(), greedy)

        next_obs, rewards, terminations, truncations, infos = envs.step(actions)
        if "episode" in infos:
            returns.extend(infos["episode"]["r"][infos["_episode"]].tolist())

        # store the transitions that stay within one episode: with next-step autoreset the
        # step after an end only starts the new episode
        keep = ~autoreset
        rb.add(obs[keep], next_obs[keep], actions[keep], rewards[keep], terminations[keep])
        obs, autoreset = next_obs, terminations | truncations

        # training
        if global_step >= args.learning_starts:
            for _ in range(max(1, args.num_envs // args.train_frequency)):
                b_obs, b_actions, b_rewards, b_next_obs, b_dones = rb.sample(
                    args.batch_size, rng, device)
                with torch.no_grad():
                    target_max = target_network(b_next_obs).max(dim=1).values
                    td_target = b_rewards + args.gamma * target_max * (1 - b_dones)
                old_val = q_network(b_obs).gather(1, b_actions[:, None]).squeeze(1)
                loss = F.mse_loss(td_target, old_val)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()

            # update target network, every target_network_frequency environment steps
            if global_step // args.target_network_frequency != (
                    global_step + args.num_envs) // args.target_network_frequency:
                for target_param, param in zip(target_network.parameters(),
                                               q_network.parameters(), strict=True):
                    target_param.data.copy_(args.tau * param.data
                                            + (1.0 - args.tau) * target_param.data)

        if (iteration + 1) % max(1, iterations // 10) == 0:
            recent = np.mean(returns[-100:]) if returns else float("nan")
            sps = int((global_step + args.num_envs) / (time.time() - start_time))
            print(f"global_step={global_step + args.num_envs}, episodic_return(last 100)="
                  f"{recent:.3f}, epsilon={epsilon:.3f}, SPS={sps}")

    envs.close()
    trained_s = time.time() - start_time
    rate = greedy_success(q_network, args, device)
    print(f"{run_name}: {iterations * args.num_envs} env steps in {trained_s:.0f} s; greedy "
          f"success {100 * rate:.1f}% on {args.eval_episodes} episodes seeded "
          f"{args.eval_seed}..")
