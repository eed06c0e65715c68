"""The Gymnasium side's costs, each beside its same-run baseline.

1. Import time, each module in a fresh interpreter, alternating, median of the repeats:
   ``usv_mujoco.gym`` (registers the ids) and ``usv_mujoco.envs.gym_env`` (the environment class,
   the simulator with it) beside Gymnasium's own ``gymnasium.envs.mujoco`` and its
   ``ant_v5`` (those need ``pip install "gymnasium[mujoco]"``; skipped without).
2. Vector steps per CPU second under random actions: ``make_vec`` native
   (``vector_entry_point``) against ``SyncVectorEnv`` of ``gymnasium.make``, alternating.

Run: ``python benchmarks/gym.py [--repeats 7]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import gymnasium
import numpy as np

import usv_mujoco.gym  # noqa: F401  (registers the ids)

MODULES = ("usv_mujoco.gym", "usv_mujoco.envs.gym_env", "gymnasium.envs.mujoco",
           "gymnasium.envs.mujoco.ant_v5")
_PROBE = ("import time; t = time.perf_counter(); import {0}; "
          "print(time.perf_counter() - t)")


def import_seconds(module: str) -> float | None:
    """Wall seconds to import ``module`` in a fresh interpreter; None if it cannot."""
    out = subprocess.run([sys.executable, "-c", _PROBE.format(module)], capture_output=True,
                         text=True)
    return float(out.stdout) if out.returncode == 0 else None


def vector_rate(env, steps: int, seed: int = 0) -> float:
    """Environment steps per CPU second of a vector env under random actions."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    start = time.process_time()
    for _ in range(steps):
        env.step(rng.integers(0, 5, env.num_envs))
    return steps * env.num_envs / (time.process_time() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    times: dict[str, list[float]] = {m: [] for m in MODULES}
    for _ in range(args.repeats):
        for module in MODULES:
            seconds = import_seconds(module)
            if seconds is not None:
                times[module].append(seconds)
    print(f"import time, median of {args.repeats} fresh interpreters (s):")
    for module, values in times.items():
        shown = (f"{statistics.median(values):.3f}" if values
                 else 'not installed (pip install "gymnasium[mujoco]")')
        print(f"  {module:32s} {shown}")
    kinds = {"native": "vector_entry_point", "sync": "sync"}
    envs = {name: gymnasium.make_vec("USV/PathPlanning-v0", num_envs=args.num_envs,
                                     vectorization_mode=mode) for name, mode in kinds.items()}
    rates: dict[str, list[float]] = {name: [] for name in kinds}
    for repeat in range(args.repeats):
        for name, env in envs.items():
            rates[name].append(vector_rate(env, args.steps, seed=repeat))
    print(f"USV/PathPlanning-v0, N = {args.num_envs}, env steps per CPU second (median):")
    for name, values in rates.items():
        print(f"  {name:8s} {statistics.median(values):9.0f}")


if __name__ == "__main__":
    main()
