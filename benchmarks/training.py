"""Training throughput: seed-episodes per wall second, K seeds trained together against one.

Run: ``python benchmarks/training.py`` (``--reference DIR`` also times the same one-seed job
with the code checked out in DIR, e.g. ``git worktree add /tmp/ref 59fb970``).

Each figure is one training job in a fresh process (``usv_mujoco.experiments.runs.training``),
timed inside it from the call to its return (so interpreter start-up and imports are left
out, the kernels' one-time compilation too: a warm-up job runs first). A job trains ``--episodes``
episodes of a method per seed on the paper's schedule, validating 16 times with the
validation episodes scaled to the method's full budget (100 per check over 2,400 episodes is
one validation episode per 1.5 training episodes), so the shares of stepping, learning and
validating are those of a real run. The ensemble's main agent trains on the shipped
sub-agents. Printed: seed-episodes/s of K = 1 and K = ``--seeds`` together and their ratio
(target >= 4x at K = 5), and with ``--reference`` the reference code's K = 1 against this
code's K = 1, all measured in this run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

NEW = """
import json, sys, time
from pathlib import Path
from usv_mujoco.experiments.runs.training import SeedRun, TrainingSetup, train_method
method, episodes, every, validation, out, *seeds = sys.argv[1:]
runs = [SeedRun(int(s), Path(out) / f"seed-{s}") for s in seeds]
setup = TrainingSetup(episodes=int(episodes), progress=False, checkpoint_every=0,
                      validate_every=int(every), validation_episodes=int(validation))
start = time.perf_counter()
train_method(method, runs, setup)
print(json.dumps({"wall_s": time.perf_counter() - start}))
"""

OLD = """
import json, sys, time
from usv_mujoco.experiments.runs.training import train_method
method, episodes, every, validation, out, seed = sys.argv[1:]
start = time.perf_counter()
train_method(method, out, episodes=int(episodes), seed=int(seed), progress=False,
             checkpoint_every=0, validate_every=int(every), validation_episodes=int(validation))
print(json.dumps({"wall_s": time.perf_counter() - start}))
"""


def job_code(source: Path) -> str:
    """The job's code for the package in ``source``: `NEW` where its training takes a
    ``TrainingSetup``, `OLD` for a checkout from before."""
    training = source / "usv_mujoco" / "experiments" / "runs" / "training.py"
    return NEW if "class TrainingSetup" in training.read_text() else OLD


def job(code: str, source: Path, method: str, episodes: int, seeds: list[int]) -> float:
    """Wall seconds of one training job run by ``code`` with the package in ``source``."""
    from usv_mujoco.experiments.methods.registry import METHODS

    budget = METHODS[method].training.episodes
    every = max(1, episodes // 16)
    validation = max(1, round(100 * episodes / budget))  # 16 checks, as over the full budget
    env = {**os.environ, "PYTHONPATH": str(source)}  # its usv_mujoco and agents, not ours
    with tempfile.TemporaryDirectory() as out:
        run = subprocess.run(
            [sys.executable, "-c", code, method, str(episodes), str(every), str(validation),
             str(Path(out) / "run"), *map(str, seeds)],
            env=env, cwd=source, capture_output=True, text=True, check=False,
        )  # run in the checkout: `-c` puts the working directory first on sys.path
    if run.returncode:
        raise RuntimeError(f"training job failed ({source}):\n{run.stderr[-3000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])["wall_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=96, help="episodes per seed")
    parser.add_argument("--seeds", type=int, default=5, help="K, the seeds trained together")
    parser.add_argument("--methods", default="per_ddqn,ensemble")
    parser.add_argument("--reference", type=Path, default=None,
                        help="a checkout of the code to compare the one-seed job with")
    args = parser.parse_args()
    job(NEW, ROOT, "goal_approaching", 2, [0, 1])  # warm-up: compiled kernels, caches
    k = args.seeds
    print(f"{'method':<12} {'job':<26} {'wall s':>8} {'seed-episodes/s':>16} {'ratio':>7}")
    for method in args.methods.split(","):
        one = job(NEW, ROOT, method, args.episodes, [0])
        together = job(NEW, ROOT, method, args.episodes, list(range(k)))
        rate_one, rate_k = args.episodes / one, k * args.episodes / together
        print(f"{method:<12} {'K = 1':<26} {one:>8.1f} {rate_one:>16.2f} {1.0:>7.2f}")
        print(f"{method:<12} {f'K = {k} together':<26} {together:>8.1f} {rate_k:>16.2f} "
              f"{rate_k / rate_one:>7.2f}")
        if args.reference is not None:
            old = job(job_code(args.reference), args.reference, method, args.episodes, [0])
            rate_old = args.episodes / old
            print(f"{method:<12} {'reference K = 1':<26} {old:>8.1f} {rate_old:>16.2f} "
                  f"{rate_old / rate_one:>7.2f}")
            print(f"{method:<12} {'this K = 1 / reference':<26} {'':>8} {'':>16} "
                  f"{rate_one / rate_old:>7.2f}")


if __name__ == "__main__":
    main()
