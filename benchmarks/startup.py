"""Fresh-interpreter time to the first step: usv ``path_planning`` against dm_control's
``point_mass/easy``, with numba's kernel cache warm and with it empty.

Each figure is the wall time of a new ``python -c`` process that imports the suite, loads the
task, resets and takes one step (interpreter start included), median of the repeats, all in
this run. The empty-cache runs point ``NUMBA_CACHE_DIR`` at a new empty folder, so every kernel
is compiled; the warm runs use the cache the first of them filled. Target: usv with a warm cache
<= 3x point_mass. Run: ``python benchmarks/startup.py [--readme]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from readme_table import write_table

USV = ("from usv_mujoco import suite\n"
       "env = suite.load('usv', 'path_planning', task_kwargs={'random': 0})\n"
       "env.reset(); env.step(2)\n")
POINT_MASS = ("from dm_control import suite\n"
              "env = suite.load('point_mass', 'easy', task_kwargs={'random': 0})\n"
              "env.reset(); env.step(0.0)\n")


def wall_time(code: str, env: dict[str, str]) -> float:
    """Seconds a fresh interpreter takes to run ``code``."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5, help="runs of each (median kept)")
    parser.add_argument("--cold-repeats", type=int, default=2, help="empty-cache runs")
    parser.add_argument("--readme", action="store_true", help="write the table into README")
    args = parser.parse_args()
    base = dict(os.environ)
    with tempfile.TemporaryDirectory() as warm_dir:
        warm = {**base, "NUMBA_CACHE_DIR": warm_dir}
        cold = []
        for _ in range(args.cold_repeats):
            with tempfile.TemporaryDirectory() as empty:
                cold.append(wall_time(USV, {**base, "NUMBA_CACHE_DIR": empty}))
        wall_time(USV, warm)  # fills the warm cache
        usv, pm = [], []
        for _ in range(args.repeats):  # alternate so that machine drift hits both alike
            usv.append(wall_time(USV, warm))
            pm.append(wall_time(POINT_MASS, base))
    usv_s, pm_s, cold_s = (statistics.median(x) for x in (usv, pm, cold))
    lines = [
        "| fresh interpreter to the first step  | seconds | x point_mass |",
        "|--------------------------------------|--------:|-------------:|",
        f"| dm_control `point_mass/easy`         | {pm_s:.2f} | 1.00 |",
        f"| usv `path_planning`, warm kernel cache | {usv_s:.2f} | {usv_s / pm_s:.2f} |",
        f"| usv `path_planning`, empty cache (compiles) | {cold_s:.2f} | {cold_s / pm_s:.2f} |",
    ]
    print("\n".join(lines))
    print(f"target: warm <= 3x point_mass ({usv_s / pm_s:.2f}x)")
    if args.readme:
        write_table("startup-table", lines)


if __name__ == "__main__":
    main()
