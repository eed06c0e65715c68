"""Learner throughput: PER-DDQN updates/s, one network and 5 batched (`agents.group.DQNGroup`,
each with its own 1e5 buffer), prioritised vs uniform replay, sum tree vs cumsum.

Run: ``python benchmarks/learner.py`` (all figures, the usv/path_planning environment
included; ``--env none`` leaves the environment out).

Every figure is a rate measured over about ``--seconds`` of wall time after a short warm-up,
single-threaded torch (as the training runs are). Unlike ``agents``, benchmarks may import
``usv_mujoco``; it is imported lazily, for ``--env DOMAIN/TASK``, which times
``usv_mujoco.suite.load(DOMAIN, TASK)`` with uniformly random actions.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable

import dm_env
import numpy as np
import torch
from dm_env import specs

from agents.dqn import DQNAgent
from agents.group import DQNGroup
from agents.replay import PrioritizedReplayBuffer, UniformReplayBuffer
from usv_mujoco.experiments.methods.registry import METHODS

BATCH = 256
GROUP = 5
"""Networks of the batched update (a method's default training seeds)."""


def rate(fn: Callable[[], object], seconds: float, warmup: int = 3) -> float:
    """Calls of ``fn`` per second."""
    for _ in range(warmup):
        fn()
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        fn()
        calls += 1
    return calls / elapsed


def fill(buffer: PrioritizedReplayBuffer, n: int, rng: np.random.Generator) -> None:
    """Add ``n`` random transitions in chunks (fast: one vectorised tree update per chunk)."""
    chunk = 100_000
    for start in range(0, n, chunk):
        m = min(chunk, n - start)
        obs = rng.normal(size=(m, buffer.obs_dim)).astype(np.float32)
        buffer.add_batch(obs, rng.integers(0, 2, m), rng.normal(size=m), obs, np.ones(m))


def env_steps_per_second(env_factory: Callable[[], dm_env.Environment], seconds: float) -> float:
    """Random-action steps per second, resets included."""
    env, rng = env_factory(), np.random.default_rng(0)
    spec = env.action_spec()

    def random_action():
        if isinstance(spec, specs.DiscreteArray):
            return int(rng.integers(spec.num_values))
        return rng.uniform(spec.minimum, spec.maximum, spec.shape).astype(spec.dtype)

    timestep = env.reset()

    def step():
        nonlocal timestep
        timestep = env.reset() if timestep.last() else env.step(random_action())

    return rate(step, seconds)


def run_benchmarks(
    *,
    obs_dim: int = 16,
    n_actions: int = 2,
    seconds: float = 1.0,
    env_factory: Callable[[], dm_env.Environment] | None = None,
) -> dict[str, float]:
    """All figures as ``{name: per-second rate or ratio}``; prints them as they come."""
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    results: dict[str, float] = {}

    def report(name: str, value: float, unit: str) -> None:
        results[name] = value
        print(f"{name:<42} {value:>12,.2f} {unit}", flush=True)

    main_scene = METHODS["ensemble"].training.config
    config = dataclasses.replace(main_scene, buffer_capacity=100_000, batch_size=BATCH)
    agent = DQNAgent(obs_dim, n_actions, config)
    fill(agent.buffer, config.buffer_capacity, rng)
    report("per_ddqn_updates_per_s (1e5 buffer)", rate(agent.update, seconds), "updates/s")
    del agent

    for k in (1, GROUP):
        group = DQNGroup(obs_dim, n_actions,
                         [dataclasses.replace(config, seed=seed) for seed in range(k)])
        for member in group.members:
            fill(member.buffer, config.buffer_capacity, rng)
        due = np.ones(k, dtype=bool)
        report(f"group_updates_per_s (K={k}, 1e5 buffers)",
               rate(lambda g=group, d=due: g.update(d), seconds), "batched updates/s")
        del group
    one = results["per_ddqn_updates_per_s (1e5 buffer)"]
    report(f"ratio time of K={GROUP} batched / one update", one / results[
        f"group_updates_per_s (K={GROUP}, 1e5 buffers)"], "(target <= 1.5)")
    # Why the batched update grows with K: one hidden layer's product for one network's batch
    # against K networks' batches, the same 32 x 32 weights (arithmetic, not call overhead).
    weight, bias = torch.randn(32, 32), torch.randn(32)
    rows = {k: torch.randn(k * BATCH, 32) for k in (1, GROUP)}
    for k, x in rows.items():
        report(f"addmm_per_s ({k * BATCH} x 32 @ 32 x 32)",
               rate(lambda x=x: torch.addmm(bias, x, weight), seconds), "products/s")
    report(f"ratio addmm time {GROUP * BATCH} / {BATCH} rows",
           results[f"addmm_per_s ({BATCH} x 32 @ 32 x 32)"]
           / results[f"addmm_per_s ({GROUP * BATCH} x 32 @ 32 x 32)"], "(1 = pure overhead)")

    td_errors = rng.normal(size=BATCH)
    for capacity, label in ((100_000, "1e5"), (1_000_000, "1e6")):
        per = PrioritizedReplayBuffer(capacity, obs_dim, rng=np.random.default_rng(1))
        fill(per, capacity, rng)

        def per_step(per: PrioritizedReplayBuffer = per) -> None:
            batch = per.sample(BATCH, beta=0.4)
            per.update_priorities(batch.indices, td_errors)

        report(f"per_sample+update_per_s ({label})", rate(per_step, seconds), "batches/s")
        uniform = UniformReplayBuffer(capacity, obs_dim, rng=np.random.default_rng(1))
        uniform.load_state_dict(per.state_dict())  # the same stored transitions
        report(f"uniform_sample_per_s ({label})", rate(lambda u=uniform: u.sample(BATCH), seconds),
               "batches/s")  # fmt: skip
        del per, uniform

    priorities = rng.exponential(size=1_000_000)

    def cumsum_step() -> None:
        """What the tree replaces: an O(N) prefix sum (and min) per batch, same outputs."""
        cumsum = np.cumsum(priorities)
        values = (np.arange(BATCH) + rng.random(BATCH)) * (cumsum[-1] / BATCH)
        indices = np.minimum(np.searchsorted(cumsum, values, side="right"), len(priorities) - 1)
        _weights = (priorities[indices] / priorities.min()) ** -0.4
        priorities[indices] = (np.abs(td_errors) + 1e-6) ** 0.6

    report("cumsum_sample+update_per_s (1e6)", rate(cumsum_step, seconds), "batches/s")

    update_s = 1.0 / results["per_ddqn_updates_per_s (1e5 buffer)"]
    per_s = 1.0 / results["per_sample+update_per_s (1e5)"]
    report("ratio per_time / update_time (1e5)", per_s / update_s, "(update includes it)")
    speedup = results["per_sample+update_per_s (1e6)"] / results["cumsum_sample+update_per_s (1e6)"]
    report("ratio tree / cumsum speed (1e6)", speedup, "x")
    if env_factory is not None:
        report("env_steps_per_s", env_steps_per_second(env_factory, seconds), "steps/s")
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", metavar="DOMAIN/TASK", default="usv/path_planning",
                        help="also time this suite task's steps ('none': skip)")
    parser.add_argument("--seconds", type=float, default=1.0, help="measuring time per figure")
    parser.add_argument("--obs-dim", type=int, default=31,
                        help="flat observation size (31: the main scene's view)")
    args = parser.parse_args()
    env_factory = None
    if args.env == "none":
        print("env timing skipped: --env none")
    else:
        try:
            from usv_mujoco import suite

            domain, task = args.env.split("/")
            suite.load(domain, task).close()  # fail here, not mid-benchmark
            env_factory = lambda: suite.load(domain, task)  # noqa: E731
        except Exception as exc:  # any failure only skips the optional env figure
            print(f"env timing skipped: cannot load {args.env!r} ({type(exc).__name__}: {exc})")
    run_benchmarks(obs_dim=args.obs_dim, seconds=args.seconds, env_factory=env_factory)


if __name__ == "__main__":
    main()
