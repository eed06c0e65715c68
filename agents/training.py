"""A generic, resumable episode loop for a learner on a ``dm_env.Environment``.

Outputs in ``out_dir``: ``metrics.csv`` (one row per episode), ``checkpoint.pt`` (everything
needed to continue) and, at the end, ``learning_curve.png``. Every file is written atomically.
The checkpoint is the one record of progress: it holds the learner, the metrics rows and the
caller's ``extra_state`` in one file, so no kill can leave them out of step. ``metrics.csv`` is
a view of its rows, rewritten after each checkpoint and again on resume.

Exact resumption: a run of n episodes and a run of k episodes resumed to n write the same
``metrics.csv`` apart from the ``wall_time_s`` column. This needs every random source to be
restored: the learner's state (including its RNGs and replay buffer), the torch RNG, and the
environment's randomness, which ``dm_env`` has no API for. Pass ``seed_env`` to reseed the
environment before every episode from ``(seed, episode)``; without it resumption is exact only
for environments whose episodes do not depend on earlier ones.

``tqdm`` is imported inside the function that uses it, and ``matplotlib`` only by
`agents.curves` when a curve is drawn, so the rest of the library imports with torch, numpy and
dm_env alone.
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

import dm_env
import numpy as np
import torch

from agents.checkpoint import (
    CheckpointError,
    atomic_write_text,
    load_checkpoint,
    save_checkpoint,
)
from agents.curves import write_learning_curve
from agents.policy import FlatView

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"
LEARNING_CURVE = "learning_curve.png"
WALL_TIME_COLUMNS = ("wall_time_s",)
"""Columns of metrics.csv that legitimately differ between otherwise identical runs."""
FLAT = FlatView()
"""The default view: the observation (an array or a mapping of arrays) as one flat vector."""
_FORMAT = "agents.training/2"
_CHECKPOINT_KEYS = ("format", "seed", "learner", "metrics", "elapsed_s", "torch_rng", "extra")


class Stateful(Protocol):
    """Something whose state a checkpoint can hold (tensors and plain data)."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class Learner(Stateful, Protocol):
    """What ``train`` needs from a learner (``DQNAgent`` implements it)."""

    @property
    def epsilon(self) -> float: ...

    def act(self, obs: np.ndarray, explore: bool = False) -> int: ...

    def observe(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, discount: float
    ) -> float | None: ...


class TrainingInterrupted(KeyboardInterrupt):
    """A run was interrupted and checkpointed: ``checkpoint`` holds its ``episodes`` episodes."""

    def __init__(self, checkpoint: Path, episodes: int) -> None:
        super().__init__(f"checkpoint {checkpoint} saved after {episodes} episodes")
        self.checkpoint = checkpoint
        self.episodes = episodes


def episode_seed(seed: int, episode: int) -> int:
    """Seed for episode ``episode`` of a run seeded ``seed`` (independent of all other episodes)."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def train(
    env: dm_env.Environment,
    learner: Learner,
    episodes: int,
    *,
    out_dir: str | Path,
    flatten: Callable[[Any], np.ndarray] = FLAT,
    act: Callable[[Any], tuple[int, int]] | None = None,
    episode_info: Callable[[dm_env.Environment], Mapping[str, Any]] | None = None,
    seed_env: Callable[[dm_env.Environment, int], None] | None = None,
    extra_state: Stateful | None = None,
    seed: int = 0,
    checkpoint_every: int = 10,
    resume: bool = False,
    progress: bool = True,
    rolling_window: int = 100,
) -> list[dict[str, Any]]:
    """Train ``learner`` until ``episodes`` episodes are done; returns all metrics rows.

    Args:
      env: the environment; its observations go through ``flatten`` before the learner.
      learner: acts on and learns from flat observations.
      episodes: total number of episodes, counting those of a resumed checkpoint.
      out_dir: where metrics.csv, checkpoint.pt and learning_curve.png are written.
      flatten: raw observation -> flat float32 learner observation.
      act: optional ``raw observation -> (env_action, learner_action)`` replacing
        ``learner.act(flatten(obs), explore=True)``; e.g. ``EnsembleAgent.explore_act``, which
        executes a sub-agent's action while the learner learns the sub-agent index.
      episode_info: ``env -> {name: scalar}`` called after each episode; the values become
        extra metric columns. A ``success`` entry drives the rolling success shown and plotted.
      seed_env: ``(env, episode_seed)`` called before each reset, for exact resumption.
      extra_state: checkpointed with the learner and restored on resume, so it always describes
        the same episodes (e.g. the best-policy record a validating ``episode_info`` keeps).
      seed: run seed, for ``seed_env``; a checkpoint only resumes a run with the same seed.
      checkpoint_every: also checkpoint every this many episodes (0: at the end and on
        interrupt only).
      resume: continue from ``out_dir/checkpoint.pt`` if it exists (a fresh start if not).
        Without ``resume`` an existing checkpoint is an error rather than silently overwritten.
      progress: show a tqdm bar with the episode, its return and the rolling success.
      rolling_window: episodes in the rolling success / return means.

    On KeyboardInterrupt the state is checkpointed and `TrainingInterrupted` raised. That
    checkpoint keeps what the learner learned during the unfinished episode, which is rerun on
    resume, so the continued run is not bit-identical to an uninterrupted one (resuming from a
    periodic or the final checkpoint is).

    Raises:
      CheckpointError: the checkpoint is unreadable or belongs to another learner or seed.
      FileExistsError: ``out_dir`` holds a checkpoint and ``resume`` is False.
      ValueError: a count out of range, or fewer episodes than the checkpoint holds.
    """
    out_dir = Path(out_dir)
    rows, elapsed = _start(out_dir, learner, extra_state, seed, resume, episodes, checkpoint_every)
    clock_zero = time.perf_counter() - elapsed

    def save() -> None:
        _save(out_dir, seed, learner, extra_state, rows, time.perf_counter() - clock_zero)

    from tqdm.auto import tqdm

    bar = tqdm(total=episodes, initial=len(rows), disable=not progress, unit="episode")
    try:
        while len(rows) < episodes:
            if seed_env is not None:
                seed_env(env, episode_seed(seed, len(rows)))
            row = {"episode": len(rows), **_run_episode(env, learner, flatten, act, episode_info)}
            row["wall_time_s"] = time.perf_counter() - clock_zero
            rows.append(row)
            bar.update(1)
            bar.set_postfix(_postfix(rows, rolling_window), refresh=False)
            if checkpoint_every and len(rows) % checkpoint_every == 0 and len(rows) < episodes:
                save()
        save()
    except KeyboardInterrupt as interrupt:
        save()
        raise TrainingInterrupted(out_dir / CHECKPOINT, len(rows)) from interrupt
    finally:
        bar.close()
    write_learning_curve(out_dir / LEARNING_CURVE, rows, rolling_window)
    return rows


def _save(out_dir: Path, seed: int, learner: Learner, extra_state: Stateful | None,
          rows: list[dict[str, Any]], elapsed_s: float) -> None:
    """Checkpoint everything needed to continue, then the metrics of the same episodes."""
    save_checkpoint(
        out_dir / CHECKPOINT,
        {
            "format": _FORMAT,
            "seed": seed,
            "learner": learner.state_dict(),
            "metrics": rows,
            "elapsed_s": elapsed_s,
            "torch_rng": torch.get_rng_state(),
            "extra": None if extra_state is None else extra_state.state_dict(),
        },
    )
    _write_metrics(out_dir / METRICS, rows)


def _run_episode(
    env: dm_env.Environment,
    learner: Learner,
    flatten: Callable[[Any], np.ndarray],
    act: Callable[[Any], tuple[int, int]] | None,
    episode_info: Callable[[dm_env.Environment], Mapping[str, Any]] | None,
) -> dict[str, Any]:
    """Play and learn from one episode; its metrics (with ``episode_info``'s)."""
    timestep = env.reset()
    obs = flatten(timestep.observation)
    episode_return, steps = 0.0, 0
    while not timestep.last():
        if act is None:
            env_action = learner_action = learner.act(obs, explore=True)
        else:
            env_action, learner_action = act(timestep.observation)
        timestep = env.step(env_action)
        next_obs = flatten(timestep.observation)
        reward = float(timestep.reward)
        learner.observe(obs, learner_action, reward, next_obs, float(timestep.discount))
        obs = next_obs
        episode_return += reward
        steps += 1
    row = {"return": episode_return, "steps": steps, "epsilon": learner.epsilon}
    if episode_info is not None:
        row.update({k: _python_scalar(v) for k, v in episode_info(env).items()})
    return row


def _check_counts(**counts: tuple[Any, int]) -> None:
    """Raise ValueError unless every ``name=(value, low)`` is an integer >= low."""
    for name, (value, low) in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def _start(out_dir: Path, learner: Learner, extra_state: Stateful | None, seed: int,
           resume: bool, episodes: int,
           checkpoint_every: int) -> tuple[list[dict[str, Any]], float]:
    """(rows, elapsed seconds) to continue from: the checkpoint's, or a fresh start."""
    _check_counts(episodes=(episodes, 1), checkpoint_every=(checkpoint_every, 0))
    path = out_dir / CHECKPOINT
    if path.exists() and not resume:
        raise FileExistsError(f"{path} exists: pass resume=True or use another out_dir")
    if not (resume and path.exists()):
        return [], 0.0
    rows, elapsed = _restore(path, learner, extra_state, seed)
    if len(rows) > episodes:
        raise ValueError(f"asked for {episodes} episodes, but the checkpoint {path} already "
                         f"holds {len(rows)}; ask for at least {len(rows)}")
    _write_metrics(out_dir / METRICS, rows)  # the checkpoint's episodes, whatever was there
    return rows, elapsed


def _restore(path: Path, learner: Learner, extra_state: Stateful | None,
             seed: int) -> tuple[list[dict[str, Any]], float]:
    state = load_checkpoint(path, required_keys=("format",))
    if state["format"] != _FORMAT:
        raise CheckpointError(path, f"format {state['format']!r} is not {_FORMAT!r} (written by "
                                    "another version: train into a new directory)")
    missing = sorted(set(_CHECKPOINT_KEYS) - state.keys())
    if missing:
        raise CheckpointError(path, f"missing entries {missing}")
    if state["seed"] != seed:
        raise CheckpointError(path, f"was written by a run with seed {state['seed']}, not {seed}")
    if (state["extra"] is None) != (extra_state is None):
        saved = "holds" if state["extra"] is not None else "has no"
        raise CheckpointError(path, f"{saved} extra state, unlike this run")
    for name, target, saved in (("learner", learner, state["learner"]),
                                ("extra state", extra_state, state["extra"])):
        try:
            if target is not None:
                target.load_state_dict(saved)
        except (KeyError, ValueError, RuntimeError, TypeError) as exc:
            raise CheckpointError(
                path, f"does not match this {name} ({type(exc).__name__}: {exc})"
            ) from exc
    torch.set_rng_state(state["torch_rng"])
    return list(state["metrics"]), float(state["elapsed_s"])


def _python_scalar(value: Any) -> Any:
    """numpy scalars -> Python scalars, so rows stay loadable with ``weights_only=True``."""
    return value.item() if isinstance(value, np.generic) else value


def _postfix(rows: list[dict[str, Any]], window: int) -> dict[str, str]:
    postfix = {"return": f"{rows[-1]['return']:.2f}"}
    if "success" in rows[-1]:
        recent = [float(r["success"]) for r in rows[-window:]]
        postfix["success"] = f"{np.mean(recent):.2f}"
    return postfix


def _write_metrics(path: Path, rows: list[dict[str, Any]]) -> None:
    columns = list(dict.fromkeys(key for row in rows for key in row))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, text.getvalue())
