"""The SB3 batch adapter's environment steps per second, stepped alone and under PPO, against
SB3's own VecEnvs.

At N = 16 and 64 environments of ``USV/PathPlanning-v0``, in the same run, alternating, median
of the repeats: `usv_mujoco.envs.sb3.make_batch_vec_env` (one batch call steps all N) on one
thread and on ``--threads`` (the batch split into sub-batches stepped concurrently) against
``make_vec_env`` with ``DummyVecEnv`` and with ``SubprocVecEnv`` (``start_method="fork"``,
one worker process per environment) of single environments. Two rates for each, environment
steps per wall second: **step**, the VecEnv's ``step`` under uniformly random actions (what the
VecEnv itself delivers, its auto-reset included), and **PPO**, ``PPO.learn`` one rollout per
call, its update included (what an SB3 user's training loop collects).

PPO in environment-bound settings, so that the figure is the environment's and SB3's per-step
cost, not the learner's: ``n_steps`` 16 per environment, a tiny network (one hidden layer of 16
units for policy and value), one epoch of one minibatch per rollout, torch on one thread, CPU.
Targets at N = 64: the adapter >= 5x the faster of the two; on 2 threads >= 1.6x itself on one
(2 free cores needed).
Run: ``python benchmarks/sb3.py [--seconds 3] [--repeats 3] [--threads 2] [--readme]``.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
import torch
from learner import rate  # benchmarks/learner.py: calls per second over a wall-time budget
from readme_table import write_table
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from usv_mujoco.envs.sb3 import make_batch_vec_env

ENV_ID = "usv_mujoco.gym:USV/PathPlanning-v0"
SIZES = (16, 64)
KINDS = ("adapter", "threaded", "dummy", "subproc")
"""The batch adapter on one thread and on ``--threads``, and make_vec_env's two VecEnvs."""
MODES = ("step", "PPO")
"""What is timed: the VecEnv's ``step`` alone, or PPO's ``learn`` on it."""
N_STEPS = 16


def make_env(kind: str, n: int, seed: int = 0, threads: int = 2) -> VecEnv:
    """N environments of `ENV_ID` as ``kind`` (`KINDS`)."""
    if kind in ("adapter", "threaded"):
        return make_batch_vec_env(ENV_ID, n_envs=n, seed=seed, env_kwargs={
            "threads": min(threads if kind == "threaded" else 1, n)})
    vec_env_cls = DummyVecEnv if kind == "dummy" else SubprocVecEnv
    vec_env_kwargs = {"start_method": "fork"} if kind == "subproc" else None
    return make_vec_env(ENV_ID, n_envs=n, seed=seed, vec_env_cls=vec_env_cls,
                        vec_env_kwargs=vec_env_kwargs)


def ppo(env: VecEnv, seed: int = 0) -> PPO:
    """PPO with the environment-bound settings of the module docstring."""
    n = env.num_envs
    return PPO("MlpPolicy", env, n_steps=N_STEPS, batch_size=N_STEPS * n, n_epochs=1,
               policy_kwargs={"net_arch": [16]}, device="cpu", seed=seed, verbose=0)


def collected_rate(model: PPO, seconds: float) -> float:
    """Environment steps per wall second of ``model.learn``, one rollout per call."""
    steps = N_STEPS * model.n_envs

    def one_rollout() -> None:
        model.learn(total_timesteps=steps, reset_num_timesteps=False)

    return steps * rate(one_rollout, seconds, warmup=1)


def stepped_rate(env: VecEnv, seconds: float, seed: int = 0) -> float:
    """Environment steps per wall second of ``env.step`` under uniformly random actions."""
    actions = iter(np.random.default_rng(seed).integers(0, env.action_space.n,
                                                        size=(1_000_000, env.num_envs)))
    env.reset()
    return env.num_envs * rate(lambda: env.step(next(actions)), seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0,
                        help="wall seconds per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--threads", type=int, default=2, help="the threaded adapter's")
    parser.add_argument("--readme", action="store_true", help="write the table into README")
    args = parser.parse_args()
    torch.set_num_threads(1)
    envs = {(kind, n): make_env(kind, n, threads=args.threads) for n in args.sizes
            for kind in KINDS}
    models = {key: ppo(env) for key, env in envs.items()}
    measure = {"step": lambda key: stepped_rate(envs[key], args.seconds),
               "PPO": lambda key: collected_rate(models[key], args.seconds)}
    rates: dict[tuple[str, str, int], list[float]] = {
        (mode, *key): [] for mode in MODES for key in envs}
    try:
        for _ in range(args.repeats):  # alternate so that machine drift hits all alike
            for mode, kind, n in rates:
                rates[(mode, kind, n)].append(measure[mode]((kind, n)))
    finally:
        for env in envs.values():
            env.close()
    median = {key: statistics.median(values) for key, values in rates.items()}
    print(f"SB3 on {ENV_ID.split(':')[1]}, env steps / s (median of {args.repeats}):")
    threaded = f"{args.threads} thr"
    print(f"{'timed':>5s} {'N':>4s} {'adapter':>9s} {threaded:>9s} {'Dummy':>9s} "
          f"{'Subproc':>9s} {'x Dummy':>8s} {'x Subproc':>10s} {'x faster':>9s} {'x 1 thr':>8s}")
    rows = [(mode, n, *(median[(mode, kind, n)] for kind in KINDS))
            for mode in MODES for n in args.sizes]
    for mode, n, adapter, more, dummy, subproc in rows:
        print(f"{mode:>5s} {n:4d} {adapter:9.0f} {more:9.0f} {dummy:9.0f} {subproc:9.0f} "
              f"{adapter / dummy:8.2f} {adapter / subproc:10.2f} "
              f"{adapter / max(dummy, subproc):9.2f} {more / adapter:8.2f}")
    if 64 in args.sizes:
        for mode in MODES:
            adapter, more, dummy, subproc = (median[(mode, kind, 64)] for kind in KINDS)
            ratio, gain = adapter / max(dummy, subproc), more / adapter
            print(f"targets at N=64, {mode}: adapter >= 5x the faster of DummyVecEnv and "
                  f"SubprocVecEnv ({ratio:.2f}x: {'met' if ratio >= 5 else 'not met'}); on "
                  f"{args.threads} threads >= 1.6x one ({gain:.2f}x: "
                  f"{'met' if gain >= 1.6 else 'not met'})")
    spread = {key: (min(v), max(v)) for key, v in rates.items()}
    print("range over the repeats: " + ", ".join(
        f"{mode} {kind} N={n} {lo:.0f}-{hi:.0f}" for (mode, kind, n), (lo, hi) in spread.items()))
    if args.readme:
        lines = [f"| timed | N | adapter | adapter, {args.threads} threads | `DummyVecEnv` | "
                 "`SubprocVecEnv` | x Dummy | x Subproc | x the faster | threads x 1 thread |",
                 "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for mode, n, adapter, more, dummy, subproc in rows:
            lines.append(f"| {mode} | {n} | {adapter:,.0f} | {more:,.0f} | {dummy:,.0f} | "
                         f"{subproc:,.0f} | {adapter / dummy:.2f} | {adapter / subproc:.2f} | "
                         f"{adapter / max(dummy, subproc):.2f} | {more / adapter:.2f} |")
        write_table("sb3-table", lines)

if __name__ == "__main__":
    main()
