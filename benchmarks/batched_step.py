"""Batched environment steps per second against the single environment and dm_control's point mass.

Every rate is environment steps per wall second under uniformly random actions, episode ends
and restarts included: ``usv/path_planning`` as ``suite.load_batch`` at N = 1, 16, 64, 256 on
one thread and at N = 64, 256 on each of ``--threads`` (one ``step`` call advances N
environments, split into T sub-batches stepped concurrently), the single ``suite.load``
environment, and dm_control's ``point_mass/easy``, all measured in the same run, alternating,
median of the repeats. Beside each batch size, the physics-only limit, measured right after
the batch in every repeat: bare ``mujoco.mj_step`` of the same N-vessel model on one thread, 5
substeps per environment step, as environment steps per second (MuJoCo's stage timers off, as
in every process that runs the kernels: `usv_mujoco.vessel.native.mujoco_timers`). Each
batch row also says how many cores the run got (the process's CPU seconds per wall second): a
shared machine may grant a process fewer cores than it has threads (``benchmarks/threads.py``
measures why), and then "x 1 thread" cannot show the overlap. The load average before and
after the run is printed. Targets: single environment >= 1.5x
point_mass; with 1 thread, N = 256 at >= 75% of its physics limit; with 2 threads, N = 64 >= 1.6x
and N = 256 >= 1.8x the same batch on 1 thread (2 free cores needed). And N = 64 on one
thread in wind and in waves (``path_planning_wind``, ``path_planning_waves``: 16 gusts or
component waves), against calm water's: each >= 60% of calm water's N = 64.
Run: ``python benchmarks/batched_step.py [--threads 1 2] [--readme]`` (``--readme`` writes the
table into the README's speed section and the manual's batches guide).
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
from dm_control import suite as dm_suite
from readme_table import write_table

from usv_mujoco import suite

SIZES = (1, 16, 64, 256)
THREADED_SIZES = (64, 256)
"""The batch sizes also measured on more than one thread."""
WEATHER = {"wind": "path_planning_wind", "waves": "path_planning_waves"}
"""The weather rows: the variant tasks (their default 16 gusts or component waves) at N = 64
on one thread, against calm water's ``path_planning`` there."""
WEATHER_SIZE = 64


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


def batch_rate(batch, seconds: float, seed: int = 0) -> tuple[float, float]:
    """Random-action environment steps per wall second of a batch (N per ``step`` call), and
    the cores it used (the process's CPU seconds per wall second)."""
    rng = np.random.default_rng(seed)
    count = batch.action_spec().num_values
    batch.reset()
    calls, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        batch.step(rng.integers(count, size=batch.num_envs))
        calls += 1
    wall = time.perf_counter() - start
    return calls * batch.num_envs / wall, (time.process_time() - cpu) / wall


def physics_limit(batch, seconds: float) -> float:
    """Environment steps per wall second of bare ``mj_step`` on the batch's own model, from
    freshly placed scenes at rest with the thrusters off and no applied force: without the
    hydrodynamic damping the env step applies, vessels left moving under thrust, or under the
    last step's hydrodynamic force, would speed up without bound (MuJoCo then warns and resets),
    and the figure would depend on where the last benchmark left them."""
    batch.reset()
    (physics,) = batch.physics  # one thread: the whole batch in one model
    model, data = physics.model.ptr, physics.data.ptr
    data.qvel[:], data.ctrl[:], data.act[:], data.qfrc_applied[:] = 0.0, 0.0, 0.0, 0.0
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        mujoco.mj_step(model, data, batch.n_sub_steps)
        calls += 1
    return calls * batch.num_envs / (time.perf_counter() - start)


def table(median: dict[tuple[str, int, int], float], threads: list[int]) -> list[str]:
    """The README's table of the medians: rates by (kind, N, T), and the cores each batch
    used by ("cores", N, T)."""
    base, pm = median[("single", 1, 1)], median[("point_mass", 1, 1)]
    lines = ["| environment | threads | env steps / s | x single env | x point_mass | physics "
             "limit (bare mj_step, 1 thread) | share of limit | x 1 thread | cores used |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
             f"| dm_control `point_mass/easy` | 1 | {pm:,.0f} | {pm / base:.2f} | 1.00 | | | | |",
             f"| usv single env | 1 | {base:,.0f} | 1.00 | {base / pm:.2f} | | | | |"]
    calm = median[("batch", WEATHER_SIZE, 1)]
    for kind in WEATHER:
        rate, cores = median[(kind, WEATHER_SIZE, 1)], median[(kind + " cores", WEATHER_SIZE, 1)]
        lines.append(f"| usv batch N = {WEATHER_SIZE}, {kind} ({WEATHER[kind]}) | 1 | "
                     f"{rate:,.0f} | {rate / base:.2f} | {rate / pm:.2f} | | "
                     f"{rate / calm:.0%} of calm water | | {cores:.2f} |")
    for n in SIZES:
        limit, alone = median[("limit", n, 1)], median[("batch", n, 1)]
        for t in threads:
            if ("batch", n, t) in median:
                rate = median[("batch", n, t)]
                lines.append(f"| usv batch N = {n} | {t} | {rate:,.0f} | {rate / base:.2f} | "
                             f"{rate / pm:.2f} | {limit:,.0f} | {rate / limit:.0%} | "
                             f"{rate / alone:.2f} | {median[('cores', n, t)]:.2f} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="wall seconds per run")
    parser.add_argument("--repeats", type=int, default=9, help="alternating runs of each")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                        help="thread counts of the N = 64 and 256 batches (1 always runs)")
    parser.add_argument("--readme", action="store_true", help="write the table into README")
    args = parser.parse_args()
    threads = sorted({1, *args.threads})
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    single = suite.load("usv", "path_planning", task_kwargs={"random": 0})
    point_mass = dm_suite.load("point_mass", "easy", task_kwargs={"random": 0})
    batches = {(n, t): suite.load_batch("usv", "path_planning", n, seeds=0, threads=t)
               for n in SIZES for t in threads if t == 1 or n in THREADED_SIZES}
    weather = {kind: suite.load_batch("usv", task, WEATHER_SIZE, seeds=0, threads=1)
               for kind, task in WEATHER.items()}
    rates: dict[tuple[str, int, int], list[float]] = {("single", 1, 1): [],
                                                      ("point_mass", 1, 1): []}
    for _ in range(args.repeats):  # alternate so that machine drift hits all alike
        rates[("single", 1, 1)].append(single_rate(single, args.seconds))
        rates[("point_mass", 1, 1)].append(single_rate(point_mass, args.seconds))
        for (n, t), batch in batches.items():
            rate, cores = batch_rate(batch, args.seconds)
            rates.setdefault(("batch", n, t), []).append(rate)
            rates.setdefault(("cores", n, t), []).append(cores)
            if t == 1:  # the same model stepped bare, right after (the next rate resets it)
                rates.setdefault(("limit", n, 1), []).append(physics_limit(batch, args.seconds))
        for kind, batch in weather.items():
            rate, cores = batch_rate(batch, args.seconds)
            rates.setdefault((kind, WEATHER_SIZE, 1), []).append(rate)
            rates.setdefault((kind + " cores", WEATHER_SIZE, 1), []).append(cores)
    median = {key: float(np.median(values)) for key, values in rates.items()}
    lines = table(median, threads)
    print("\n".join(lines))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    base, pm = median[("single", 1, 1)], median[("point_mass", 1, 1)]
    share = median[("batch", 256, 1)] / median[("limit", 256, 1)]
    print(f"targets: single >= 1.5x point_mass ({base / pm:.2f}x); 1 thread N=256 >= 75% of the "
          f"physics limit ({share:.0%})")
    for kind in WEATHER:
        share = median[(kind, WEATHER_SIZE, 1)] / median[("batch", WEATHER_SIZE, 1)]
        print(f"targets: N={WEATHER_SIZE} with {kind} >= 60% of calm water's steps/s "
              f"({share:.0%})")
    if 2 in threads:
        for n, goal in ((64, 1.6), (256, 1.8)):
            gain = median[("batch", n, 2)] / median[("batch", n, 1)]
            print(f"targets: 2 threads N={n} >= {goal}x 1 thread ({gain:.2f}x)")
    if args.readme:
        write_table("speed-table", lines)


if __name__ == "__main__":
    main()
