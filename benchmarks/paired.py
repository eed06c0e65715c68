"""Paired speed of environments against each other, in slices alternated across processes.

Each ``SPEC`` is ``[DIR:]KIND[:N[:T]]``: an environment stepped under uniformly random actions,
episode restarts included (`batched_step.py`'s timers), in a process of its own that imports
the package from ``DIR`` (default: this checkout), so that two checkouts compare in one run.
KIND: ``single`` (the single ``usv/path_planning`` environment), ``point_mass`` (dm_control's
``point_mass/easy``, in a process that imports the package too, as in `batched_step.py`), or a
task name (a batch of N environments on T threads, ``suite.load_batch``). The processes
start, warm up, then take turns: each steps for ``--slice`` seconds while the others wait,
``--rounds`` times, the order reversed every round. A shared machine's speed drifts over
seconds; slices a fraction of a second apart see the same machine, so the ratio of paired
slices holds where the rates of runs minutes apart do not (this project's 2-core machine reads
the same batch anywhere from 150k to 290k environment steps/s).

Printed: each environment's median rate (environment steps per wall second) with its range,
and each one's median ratio of paired slices to the first SPEC's.
Run: ``python benchmarks/paired.py ../main:path_planning:256:1 path_planning:256:1``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def make_stepper(kind: str, num_envs: int, threads: int):
    """A function that steps ``kind`` for about the seconds it is given and returns its rate
    (`batched_step.py`'s timers: a reset, then random actions)."""
    from batched_step import batch_rate, single_rate, suite
    if kind == "single":
        env = suite.load("usv", "path_planning", task_kwargs={"random": 0})
        return lambda seconds: single_rate(env, seconds)
    if kind == "point_mass":
        from dm_control import suite as dm_suite
        env = dm_suite.load("point_mass", "easy", task_kwargs={"random": 0})
        return lambda seconds: single_rate(env, seconds)
    batch = suite.load_batch("usv", kind, num_envs, seeds=0, threads=threads)
    return lambda seconds: batch_rate(batch, seconds)[0]


def serve(kind: str, num_envs: int, threads: int) -> None:
    """A worker: warm up, say so, then step for each number of seconds read on stdin."""
    step = make_stepper(kind, num_envs, threads)
    step(1.0)
    print("ready", flush=True)
    for line in sys.stdin:
        print(step(float(line)), flush=True)


def parse(spec: str) -> tuple[Path, list[str]]:
    """``[DIR:]KIND[:N[:T]]`` as the checkout and the worker's arguments; ValueError if bad."""
    parts = spec.split(":")
    folder = ROOT
    if parts and (os.sep in parts[0] or parts[0].startswith(".")):
        folder = Path(parts.pop(0)).resolve()
    if not parts or len(parts) > 3 or not all(p.isdigit() for p in parts[1:]):
        raise ValueError(f"a spec is [DIR:]KIND[:N[:T]] (KIND single, point_mass or a task; N, "
                         f"T integers), got {spec!r}")
    if not (folder / "usv_mujoco").is_dir():
        raise ValueError(f"{folder} holds no usv_mujoco package (spec {spec!r})")
    sizes = parts[1:] + ["64", "1"][len(parts) - 1:]  # N = 64, T = 1 where not given
    return folder, [parts[0], *sizes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("specs", nargs="*", metavar="SPEC")
    parser.add_argument("--slice", type=float, default=0.5, help="seconds per turn")
    parser.add_argument("--rounds", type=int, default=16, help="turns of each")
    parser.add_argument("--serve", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        kind, num_envs, threads = args.serve
        serve(kind, int(num_envs), int(threads))
        return
    if len(args.specs) < 2:
        parser.error("give at least two SPECs")
    workers = []
    for spec in args.specs:
        folder, worker = parse(spec)
        process = subprocess.Popen(
            [sys.executable, __file__, "--serve", *worker], cwd=folder, text=True,
            env={**os.environ, "PYTHONPATH": str(folder)}, stdin=subprocess.PIPE,
            stdout=subprocess.PIPE)
        if process.stdout.readline().strip() != "ready":
            raise SystemExit(f"{spec}: the worker did not start")
        workers.append(process)
    rates = np.zeros((len(workers), args.rounds))
    for round_ in range(args.rounds):
        order = range(len(workers)) if round_ % 2 == 0 else reversed(range(len(workers)))
        for i in order:
            workers[i].stdin.write(f"{args.slice}\n")
            workers[i].stdin.flush()
            rates[i, round_] = float(workers[i].stdout.readline())
    for process in workers:
        process.stdin.close()
        process.wait()
    width = max(len(spec) for spec in args.specs)
    for spec, row in zip(args.specs, rates, strict=True):
        print(f"{spec:{width}}  median {np.median(row):11,.0f}  range {row.min():11,.0f} .. "
              f"{row.max():11,.0f} env steps/s")
    for spec, row in zip(args.specs[1:], rates[1:], strict=True):
        print(f"{spec:{width}}  / {args.specs[0]}: {np.median(row / rates[0]):.3f} "
              f"(median of {args.rounds} paired slices)")


if __name__ == "__main__":
    main()
