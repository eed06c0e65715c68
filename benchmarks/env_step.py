"""Environment steps per second: ``usv/path_planning`` against dm_control's ``point_mass/easy``.

Both under uniformly random actions, resets included, measured in the same run; prints both
rates and their ratio (target: at least 0.5x point_mass). Run: ``python benchmarks/env_step.py``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from dm_control import suite as dm_suite

from usv_mujoco import suite


def steps_per_second(env, seconds: float, seed: int = 0) -> float:
    """Random-action environment steps per wall second over about ``seconds``."""
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    discrete = np.issubdtype(spec.dtype, np.integer)
    env.reset()
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        if discrete:
            action = rng.integers(spec.num_values)
        else:
            action = rng.uniform(spec.minimum, spec.maximum)
        if env.step(action).last():
            env.reset()
        steps += 1
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0, help="wall seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each")
    args = parser.parse_args()
    usv_env = suite.load("usv", "path_planning", task_kwargs={"random": 0})
    point_mass = dm_suite.load("point_mass", "easy", task_kwargs={"random": 0})
    usv_rates, pm_rates = [], []
    for _ in range(args.repeats):  # alternate so that machine drift hits both alike
        usv_rates.append(steps_per_second(usv_env, args.seconds))
        pm_rates.append(steps_per_second(point_mass, args.seconds))
    usv_rate, pm_rate = float(np.median(usv_rates)), float(np.median(pm_rates))
    print(f"usv/path_planning : {usv_rate:8.0f} env steps / s (0.2 s control step, 5 substeps)")
    print(f"point_mass/easy   : {pm_rate:8.0f} env steps / s (dm_control, same run)")
    print(f"ratio             : {usv_rate / pm_rate:8.2f}x   (target >= 0.5x)")


if __name__ == "__main__":
    main()
