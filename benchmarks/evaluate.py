"""Evaluation throughput: episodes per second with 1 and 2 worker processes.

Runs the shipped ensemble (or ``--method``) on the same seeded path_planning episodes with each
worker count in one run and prints both rates and the speed-up (results are identical).
Run: ``python benchmarks/evaluate.py [--episodes 200] [--method ensemble]``.
"""

from __future__ import annotations

import argparse
import json
import time

from usv_mujoco.experiments.runs.evaluation import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--method", default="ensemble")
    args = parser.parse_args()
    rates, reports = {}, {}
    for workers in (1, 2):
        start = time.perf_counter()
        reports[workers], _ = evaluate([args.method], episodes=args.episodes, seed=0,
                                       workers=workers)
        rates[workers] = args.episodes / (time.perf_counter() - start)
    same = json.dumps(reports[1].to_json(), sort_keys=True) == json.dumps(
        reports[2].to_json(), sort_keys=True)
    print(f"{args.method}, path_planning, {args.episodes} episodes (process start included)")
    print(f"1 worker  : {rates[1]:6.2f} episodes / s")
    print(f"2 workers : {rates[2]:6.2f} episodes / s   speed-up {rates[2] / rates[1]:.2f}x")
    print(f"identical results: {same}")


if __name__ == "__main__":
    main()
