"""Batched environment steps per second against the single environment and dm_control's point mass.

Every rate is environment steps per wall second under uniformly random actions, episode ends
and restarts included: ``usv/path_planning`` as ``suite.load_batch`` at N = 1, 16, 64, 256
(one ``step`` call advances N environments), the single ``suite.load`` environment, and
dm_control's ``point_mass/easy``, all measured in the same run, alternating, median of the
repeats. Beside each batch size, the physics-only limit: bare ``mujoco.mj_step`` of the same
N-vessel model, 5 substeps per environment step, as environment steps per second. Targets:
single environment >= 1x point_mass, N = 64 >= 10x, N = 256 >= 20x.
Run: ``python benchmarks/batched_step.py [--readme]`` (``--readme`` writes the table into the
README's speed section and the manual's batches guide).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from dm_control import suite as dm_suite
from readme_table import write_table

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


def physics_limit(batch, seconds: float) -> float:
    """Environment steps per wall second of bare ``mj_step`` on the batch's own model, from
    freshly placed scenes at rest with the thrusters off: without the hydrodynamic damping the
    env step applies, vessels left moving under thrust would speed up without bound (MuJoCo
    then warns and resets), and the figure would depend on where the last benchmark left them."""
    batch.reset()
    model, data = batch.physics.model.ptr, batch.physics.data.ptr
    data.qvel[:], data.ctrl[:], data.act[:] = 0.0, 0.0, 0.0
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        mujoco.mj_step(model, data, batch.n_sub_steps)
        calls += 1
    return calls * batch.num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=3.0, help="wall seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each")
    parser.add_argument("--readme", action="store_true", help="write the table into README")
    args = parser.parse_args()
    single = suite.load("usv", "path_planning", task_kwargs={"random": 0})
    point_mass = dm_suite.load("point_mass", "easy", task_kwargs={"random": 0})
    batches = {n: suite.load_batch("usv", "path_planning", n, seeds=0) for n in SIZES}
    rates: dict[str, list[float]] = {"single": [], "point_mass": [],
                                     **{f"N={n}": [] for n in SIZES},
                                     **{f"limit N={n}": [] for n in SIZES}}
    for _ in range(args.repeats):  # alternate so that machine drift hits all alike
        rates["single"].append(single_rate(single, args.seconds))
        rates["point_mass"].append(single_rate(point_mass, args.seconds))
        for n, batch in batches.items():
            rates[f"N={n}"].append(batch_rate(batch, args.seconds))
    for n, batch in batches.items():  # after the episodes: the same model, stepped bare
        rates[f"limit N={n}"].append(physics_limit(batch, args.seconds))
    median = {name: float(np.median(values)) for name, values in rates.items()}
    base, pm = median["single"], median["point_mass"]
    lines = ["| environment | env steps / s | x single env | x point_mass | physics limit "
             "(bare mj_step) | share of limit |",
             "|---|---:|---:|---:|---:|---:|",
             f"| dm_control `point_mass/easy` | {pm:,.0f} | {pm / base:.2f} | 1.00 | | |",
             f"| usv single env | {base:,.0f} | 1.00 | {base / pm:.2f} | | |"]
    for n in SIZES:
        rate, limit = median[f"N={n}"], median[f"limit N={n}"]
        lines.append(f"| usv batch N = {n} | {rate:,.0f} | {rate / base:.2f} | {rate / pm:.2f} "
                     f"| {limit:,.0f} | {rate / limit:.0%} |")
    print("\n".join(lines))
    print(f"targets: single >= 1x point_mass ({base / pm:.2f}x), N=64 >= 10x "
          f"({median['N=64'] / pm:.1f}x), N=256 >= 20x ({median['N=256'] / pm:.1f}x)")
    if args.readme:
        write_table("speed-table", lines)


if __name__ == "__main__":
    main()
