"""Batched environment steps per second against the single environment and dm_control's point mass.

Every rate is environment steps per wall second under uniformly random actions, episode ends
and restarts included: ``usv/path_planning`` as ``suite.load_batch`` at N = 1, 16, 64, 256
(one ``step`` call advances N environments), the single ``suite.load`` environment, and
dm_control's ``point_mass/easy``, all measured in the same run, alternating, median of the
repeats. Targets at N = 64: at least 10x the single environment and 3x point_mass.
Run: ``python benchmarks/batched_step.py``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from dm_control import suite as dm_suite

from usv_mujoco import suite

SIZES = (1, 16, 64, 256)


def single_rate(env, seconds: float, seed: int = 0) -> float:
    """Random-action steps per wall second of a dm_env environment."""
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    discrete = np.issubdtype(spec.dtype, np.integer)
    env.reset()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        action = (rng.integers(spec.num_values) if discrete
                  else rng.uniform(spec.minimum, spec.maximum))
        if env.step(action).last():
            env.reset()
        steps += 1
    return steps / (time.perf_counter() - start)


def batch_rate(batch, seconds: float, seed: int = 0) -> float:
    """Random-action environment steps per wall second of a batch (N per ``step`` call)."""
    rng = np.random.default_rng(seed)
    count = batch.action_spec().num_values
    batch.reset()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        batch.step(rng.integers(count, size=batch.num_envs))
        calls += 1
    return calls * batch.num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=3.0, help="wall seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each")
    args = parser.parse_args()
    single = suite.load("usv", "path_planning", task_kwargs={"random": 0})
    point_mass = dm_suite.load("point_mass", "easy", task_kwargs={"random": 0})
    batches = {n: suite.load_batch("usv", "path_planning", n, seeds=0) for n in SIZES}
    rates: dict[str, list[float]] = {"single": [], "point_mass": [],
                                     **{f"N={n}": [] for n in SIZES}}
    for _ in range(args.repeats):  # alternate so that machine drift hits all alike
        rates["single"].append(single_rate(single, args.seconds))
        rates["point_mass"].append(single_rate(point_mass, args.seconds))
        for n, batch in batches.items():
            rates[f"N={n}"].append(batch_rate(batch, args.seconds))
    median = {name: float(np.median(values)) for name, values in rates.items()}
    base, pm = median["single"], median["point_mass"]
    print(f"{'':22s} {'env steps/s':>12s} {'x single':>9s} {'x point_mass':>13s}")
    print(f"{'point_mass/easy':22s} {pm:12.0f} {pm / base:9.2f} {1.0:13.2f}")
    print(f"{'usv single env':22s} {base:12.0f} {1.0:9.2f} {base / pm:13.2f}")
    for n in SIZES:
        rate = median[f"N={n}"]
        print(f"{'usv batch N=' + str(n):22s} {rate:12.0f} {rate / base:9.2f} {rate / pm:13.2f}")
    at_64 = median["N=64"]
    print(f"targets at N=64: >= 10x single ({at_64 / base:.1f}x), >= 3x point_mass "
          f"({at_64 / pm:.1f}x)")


if __name__ == "__main__":
    main()
