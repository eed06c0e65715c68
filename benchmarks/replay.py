"""Seconds to write an HTML replay (record + HTML) against seconds to simulate the same episode.

The episode: the random method in ``usv/path_planning``, the first scene seed whose episode
runs to the 60 s time limit (300 control steps), collisions not ending it. Both sides run the
same actions on the same, already built environment (as its batch of one), in the same run;
prints both times (medians over repeats), their ratio and the HTML size.
Run: ``python benchmarks/replay.py``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from usv_mujoco.experiments.methods.registry import load_policy
from usv_mujoco.experiments.runs.replays import record_episode
from usv_mujoco.experiments.runs.rollout import make_env, run_episodes
from usv_mujoco.render import write_html
from usv_mujoco.suite import constants

TASK = "path_planning"
FULL_STEPS = round(constants.TIME_LIMIT_S / constants.CONTROL_TIMESTEP_S)


def full_length_seed(env, tries: int = 200) -> int:
    """First seed whose random episode (policy seeded alike) lasts the whole time limit."""
    for seed in range(tries):
        played, = run_episodes(env.batch, load_policy("random", seed=seed), [seed])
        if played.steps == FULL_STEPS:
            return seed
    raise RuntimeError(f"no random episode of {FULL_STEPS} steps in seeds 0..{tries - 1}")


def median_seconds(run: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="runs of each, median reported")
    args = parser.parse_args()
    env = make_env(TASK, terminate_on_collision=False)
    seed = full_length_seed(env)
    out = Path(tempfile.mkdtemp(prefix="usv-replay-bench-")) / "replay.html"

    def simulate() -> None:
        run_episodes(env.batch, load_policy("random", seed=seed), [seed])

    def replay() -> None:
        recording = record_episode(env, load_policy("random", seed=seed), seed, method="random")
        write_html(recording, out)

    simulate_s = median_seconds(simulate, args.repeats)
    replay_s = median_seconds(replay, args.repeats)
    recording = record_episode(env, load_policy("random", seed=seed), seed, method="random")
    html_s = median_seconds(lambda: write_html(recording, out), args.repeats)
    print(f"episode      : {TASK}, random method, seed {seed}, {FULL_STEPS} steps (60 s)")
    print(f"simulate     : {simulate_s:7.3f} s   (run_episodes, same run)")
    print(f"write replay : {replay_s:7.3f} s   (record_episode + write_html)")
    print(f"  of which   : {html_s:7.3f} s   write_html (draw the scene, export the page)")
    print(f"ratio        : {replay_s / simulate_s:7.1f}x")
    print(f"HTML size    : {out.stat().st_size / 1e6:7.2f} MB   ({out})")


if __name__ == "__main__":
    main()
