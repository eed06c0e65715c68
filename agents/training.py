"""A generic, resumable episode loop for a learner on a ``dm_env.Environment``.

`train` plays one learner on one environment; `train_group` several learners (one method's
training seeds) on a batch. Outputs in ``out_dir``: ``metrics.csv`` (one row per episode),
``checkpoint.pt`` (everything needed to continue) and, at the end, ``learning_curve.png``.
Every file is written atomically.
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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import dm_env
import numpy as np
import torch

from agents.checkpoint import (
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
)
from agents.curves import write_learning_curve
from agents.files import atomic_write_text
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
    """A run was interrupted and checkpointed: ``checkpoint`` holds its ``episodes`` episodes
    (a group's: the checkpoints in ``checkpoint``, at least ``episodes`` episodes each)."""

    def __init__(self, checkpoint: Path, episodes: int) -> None:
        super().__init__(f"checkpoint {checkpoint} saved after {episodes} episodes")
        self.checkpoint = checkpoint
        self.episodes = episodes


def episode_seed(seed: int, episode: int) -> int:
    """Seed for episode ``episode`` of a run seeded ``seed`` (independent of all other episodes)."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


@dataclass(frozen=True)
class Schedule:
    """How long a run (`train`) or each member of a group (`train_group`) trains, and how it
    keeps its records."""

    episodes: int
    """Episodes of the run or of every member, counting those of a resumed checkpoint."""
    checkpoint_every: int = 10
    """Checkpoint a run or member every this many of its episodes (0: at the end and on
    interrupt)."""
    resume: bool = False
    """Continue from the checkpoint (each member from its own), if there is one; without it an
    existing checkpoint is an error."""
    progress: bool = True
    """Show one tqdm bar over all the episodes (a group's: every member's)."""
    rolling_window: int = 100
    """Episodes in the rolling success / return shown and plotted."""


@dataclass(frozen=True)
class EpisodeHooks:
    """How `train` sees, plays and records its environment's episodes."""

    flatten: Callable[[Any], np.ndarray] = FLAT
    """Raw observation -> the learner's flat float32 observation."""
    act: Callable[[Any], tuple[int, int]] | None = None
    """``raw observation -> (env_action, learner_action)`` replacing
    ``learner.act(flatten(obs), explore=True)``; e.g. ``EnsembleAgent.explore_act``, which
    executes a sub-agent's action while the learner learns the sub-agent index."""
    episode_info: Callable[[dm_env.Environment], Mapping[str, Any]] | None = None
    """``env -> {name: scalar}`` after each episode: extra metric columns (a ``success``
    entry drives the rolling success shown and plotted)."""
    seed_env: Callable[[dm_env.Environment, int], None] | None = None
    """``(env, episode_seed)`` before each reset, for exact resumption."""
    begin_episode: Callable[[], None] | None = None
    """Called before each episode: e.g. ``EnsembleAgent.reset``, which frees a choice held
    from the last episode (`agents.ensemble.ControlHold`)."""


def train(
    env: dm_env.Environment,
    learner: Learner,
    schedule: Schedule,
    *,
    out_dir: str | Path,
    hooks: EpisodeHooks = EpisodeHooks(),
    extra_state: Stateful | None = None,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Train ``learner`` on ``env`` until ``schedule.episodes`` episodes are done (counting a
    resumed checkpoint's); returns all metrics rows, written with the checkpoint and the
    learning curve to ``out_dir``. ``hooks`` say how observations reach the learner and what
    each episode records; ``extra_state`` is checkpointed with the learner and restored on
    resume, so it always describes the same episodes (e.g. the best-policy record a validating
    ``episode_info`` keeps); ``seed`` is the run's, for ``hooks.seed_env`` (a checkpoint
    resumes only a run of the same seed). Without ``schedule.resume`` an existing checkpoint
    is an error rather than silently overwritten.

    On KeyboardInterrupt the state is checkpointed and `TrainingInterrupted` raised. That
    checkpoint keeps what the learner learned during the unfinished episode, which is rerun on
    resume, so the continued run is not bit-identical to an uninterrupted one (resuming from a
    periodic or the final checkpoint is).

    Raises:
      CheckpointError: the checkpoint is unreadable or belongs to another learner or seed.
      FileExistsError: ``out_dir`` holds a checkpoint and ``schedule.resume`` is False.
      ValueError: a count out of range, or fewer episodes than the checkpoint holds.
    """
    out_dir, episodes = Path(out_dir), schedule.episodes
    rows, elapsed = _start(out_dir, learner, extra_state, seed, schedule.resume, episodes,
                           schedule.checkpoint_every)
    clock_zero = time.perf_counter() - elapsed

    def save() -> None:
        _save(out_dir, seed, learner, extra_state, rows, time.perf_counter() - clock_zero)

    from tqdm.auto import tqdm

    bar = tqdm(total=episodes, initial=len(rows), disable=not schedule.progress, unit="episode")
    try:
        while len(rows) < episodes:
            if hooks.seed_env is not None:
                hooks.seed_env(env, episode_seed(seed, len(rows)))
            row = {"episode": len(rows), **_run_episode(env, learner, hooks)}
            row["wall_time_s"] = time.perf_counter() - clock_zero
            rows.append(row)
            bar.update(1)
            bar.set_postfix(_postfix(rows, schedule.rolling_window), refresh=False)
            every = schedule.checkpoint_every
            if every and len(rows) % every == 0 and len(rows) < episodes:
                save()
        save()
    except KeyboardInterrupt as interrupt:
        save()
        raise TrainingInterrupted(out_dir / CHECKPOINT, len(rows)) from interrupt
    finally:
        bar.close()
    write_learning_curve(out_dir / LEARNING_CURVE, rows, schedule.rolling_window)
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


def _run_episode(env: dm_env.Environment, learner: Learner,
                 hooks: EpisodeHooks) -> dict[str, Any]:
    """Play and learn from one episode; its metrics (with ``hooks.episode_info``'s)."""
    if hooks.begin_episode is not None:
        hooks.begin_episode()
    timestep = env.reset()
    obs = hooks.flatten(timestep.observation)
    episode_return, steps = 0.0, 0
    while not timestep.last():
        if hooks.act is None:
            env_action = learner_action = learner.act(obs, explore=True)
        else:
            env_action, learner_action = hooks.act(timestep.observation)
        timestep = env.step(env_action)
        next_obs = hooks.flatten(timestep.observation)
        reward = float(timestep.reward)
        learner.observe(obs, learner_action, reward, next_obs, float(timestep.discount))
        obs = next_obs
        episode_return += reward
        steps += 1
    row = {"return": episode_return, "steps": steps, "epsilon": learner.epsilon}
    if hooks.episode_info is not None:
        row.update({k: _python_scalar(v) for k, v in hooks.episode_info(env).items()})
    return row


def check_counts(**counts: tuple[Any, int]) -> None:
    """Raise ValueError unless every ``name=(value, low)`` is an integer >= low."""
    for name, (value, low) in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def _start(out_dir: Path, learner: Learner, extra_state: Stateful | None, seed: int,
           resume: bool, episodes: int,
           checkpoint_every: int) -> tuple[list[dict[str, Any]], float]:
    """(rows, elapsed seconds) to continue from: the checkpoint's, or a fresh start."""
    check_counts(episodes=(episodes, 1), checkpoint_every=(checkpoint_every, 0))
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


# -- a group: several learners (one method's training seeds) trained together ------------------

@dataclass(frozen=True)
class Member:
    """One member of a group: its run seed and its training directory (today's layout)."""

    seed: int
    out_dir: Path


class GroupLearner(Protocol):
    """What `train_group` needs from its learners (``agents.group.DQNGroup`` implements it):
    member k's state is a single learner's, so each member's checkpoint is a single run's."""

    def __len__(self) -> int: ...

    def act(self, obs: np.ndarray, members: np.ndarray, explore: bool = False) -> np.ndarray: ...

    def observe(self, members: np.ndarray, obs: np.ndarray, actions: np.ndarray,
                rewards: np.ndarray, next_obs: np.ndarray, discounts: np.ndarray) -> None: ...

    def epsilon(self, member: int) -> float: ...

    def state_dict(self, member: int) -> dict[str, Any]: ...

    def load_state_dict(self, member: int, state: dict[str, Any]) -> None: ...


class GroupActor(Protocol):
    """How the members see their environments' observations."""

    def inputs(self, observations: Any, members: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray | None]:
        """The learner inputs (N, D) of member ``members[i]``'s observation row i, and the
        environment action each learner action stands for (N, A) (None: the learner's action
        is the environment's; an ensemble's main agent picks a sub-agent, whose proposal is
        executed)."""
        ...

    def start_slots(self, members: np.ndarray) -> None:
        """Members ``members`` start episodes (an actor may hold state per member)."""
        ...

    def held(self, actions: np.ndarray, members: np.ndarray) -> np.ndarray:
        """The learner actions executed for the learners' ``actions`` of members ``members``:
        what the learners are credited with (an ensemble's minimum time in control)."""
        ...


class GroupRecorder(Protocol):
    """Per-episode metrics of the members, of which some may come later (a validation played
    for several members at once), and each member's record for its checkpoint."""

    def episode_end(self, member: int, envs: Any) -> Mapping[str, Any]: ...

    def late_columns(self, final: bool) -> list[tuple[int, int, Mapping[str, Any]]]:
        """Columns that are ready now (all of them when ``final``), as (member, episode,
        columns)."""
        ...

    def state_dict(self, member: int) -> dict[str, Any]: ...

    def load_state_dict(self, member: int, state: dict[str, Any]) -> None: ...


class _MemberState:
    """Member ``member``'s part of a per-member state (a checkpoint's learner or extra)."""

    def __init__(self, owner: Any, member: int) -> None:
        self.owner, self.member = owner, member

    def state_dict(self) -> dict[str, Any]:
        return self.owner.state_dict(self.member)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.owner.load_state_dict(self.member, state)


def train_group(
    envs: Any,
    learners: GroupLearner,
    members: Sequence[Member],
    schedule: Schedule,
    actor: GroupActor,
    recorder: GroupRecorder | None = None,
    seed_env: Callable[[Any, int, int], None] | None = None,
) -> list[list[dict[str, Any]]]:
    """Train every member for ``schedule.episodes`` episodes, member k in environment k of the
    batch ``envs``; returns each member's metrics rows.

    ``envs`` is a batch of ``len(members)`` environments (``reset(env_ids)``, ``step(actions,
    env_ids)`` with dm_env step types per environment). Each member plays its own episodes:
    before each, ``seed_env(envs, k, episode_seed(seed_k, episode))`` reseeds its environment,
    which is reset at once, so every member takes one environment step per batch step and
    learns on its own schedule. Each member's directory gets what `train` writes for one run
    (checkpoint, metrics.csv, learning curve), and a member's rows are those of its seed alone
    (`GroupLearner`), whatever the others do; so is its resumption from its own checkpoint.
    """
    if len(learners) != len(members):
        raise ValueError(f"{len(learners)} learners for {len(members)} members")
    records = _GroupRecords(members, learners, recorder, schedule)
    from tqdm.auto import tqdm

    bar = tqdm(total=len(members) * schedule.episodes, initial=sum(map(len, records.rows)),
               disable=not schedule.progress, unit="episode")
    loop = _GroupLoop(envs, learners, actor, len(members))
    try:
        loop.begin(records.unfinished(range(len(members))), records.rows, members, seed_env)
        while loop.active.any():
            for i in loop.step():
                records.add_episode(i, loop.episode_metrics(i), envs)
                bar.update(1)
                bar.set_postfix(_postfix(records.rows[i], schedule.rolling_window),
                                refresh=False)
            _fill_late(records.rows, recorder, final=False)
            records.checkpoint(loop.ended)
            loop.active[loop.ended] = False
            loop.begin(records.unfinished(loop.ended), records.rows, members, seed_env)
        _fill_late(records.rows, recorder, final=True)
        records.save_all()
    except KeyboardInterrupt as interrupt:
        records.save_all()
        place = (members[0].out_dir / CHECKPOINT if len(members) == 1
                 else _common_parent(members))
        raise TrainingInterrupted(place, min(map(len, records.rows))) from interrupt
    finally:
        bar.close()
    for member, member_rows in zip(members, records.rows, strict=True):
        write_learning_curve(member.out_dir / LEARNING_CURVE, member_rows,
                             schedule.rolling_window)
    return records.rows


class _GroupRecords:
    """Each member's metrics rows, clock and checkpoint (started or resumed as `train`'s)."""

    def __init__(self, members: Sequence[Member], learners: GroupLearner,
                 recorder: GroupRecorder | None, schedule: Schedule) -> None:
        self.members, self.recorder, self.schedule = members, recorder, schedule
        k = len(members)
        self.extras = [None if recorder is None else _MemberState(recorder, i) for i in range(k)]
        self.states = [_MemberState(learners, i) for i in range(k)]
        started = [_start(m.out_dir, self.states[i], self.extras[i], m.seed, schedule.resume,
                          schedule.episodes, schedule.checkpoint_every)
                   for i, m in enumerate(members)]
        self.rows = [rows for rows, _ in started]
        now = time.perf_counter()
        self.clock_zero = [now - elapsed for _, elapsed in started]

    def unfinished(self, ids) -> list[int]:
        """Those of members ``ids`` with episodes still to play."""
        return [i for i in ids if len(self.rows[i]) < self.schedule.episodes]

    def add_episode(self, i: int, metrics: dict[str, Any], envs: Any) -> None:
        """Member ``i``'s row of the episode it just ended (with the recorder's columns)."""
        row = {"episode": len(self.rows[i]), **metrics}
        if self.recorder is not None:
            row.update({n: _python_scalar(v)
                        for n, v in self.recorder.episode_end(i, envs).items()})
        row["wall_time_s"] = time.perf_counter() - self.clock_zero[i]
        self.rows[i].append(row)

    def checkpoint(self, ids) -> None:
        """Save those of members ``ids`` due a periodic checkpoint."""
        every = self.schedule.checkpoint_every
        for i in self.unfinished(ids):
            if every and len(self.rows[i]) % every == 0:
                self.save(i)

    def save(self, i: int) -> None:
        member = self.members[i]
        _save(member.out_dir, member.seed, self.states[i], self.extras[i], self.rows[i],
              time.perf_counter() - self.clock_zero[i])

    def save_all(self) -> None:
        for i in range(len(self.members)):
            self.save(i)


class _GroupLoop:
    """The members' environments and learners, one batch step at a time."""

    def __init__(self, envs: Any, learners: GroupLearner, actor: GroupActor, k: int) -> None:
        self.envs, self.learners, self.actor = envs, learners, actor
        self.active = np.zeros(k, dtype=bool)
        self.ended = np.zeros(0, dtype=np.int64)
        self.inputs: np.ndarray | None = None
        self.options: np.ndarray | None = None
        self.returns = np.zeros(k)
        self.steps = np.zeros(k, dtype=np.int64)

    def begin(self, ids, rows: list[list[dict[str, Any]]], members: Sequence[Member],
              seed_env: Callable[[Any, int, int], None] | None) -> None:
        """Reseed and reset environments ``ids`` for their members' next episodes."""
        ids = np.asarray(ids, dtype=np.int64)
        if not len(ids):
            return
        if seed_env is not None:
            for i in ids:
                seed_env(self.envs, int(i), episode_seed(members[i].seed, len(rows[i])))
        self.actor.start_slots(ids)
        inputs, options = self.actor.inputs(self.envs.reset(ids).observation, ids)
        self._store(ids, inputs, options)
        self.returns[ids], self.steps[ids], self.active[ids] = 0.0, 0, True

    def step(self) -> np.ndarray:
        """One environment step of every active member, learning from it; the members whose
        episodes ended (also kept as ``ended``)."""
        ids = np.flatnonzero(self.active)
        obs = self.inputs[ids]
        actions = self.actor.held(self.learners.act(obs, ids, explore=True), ids)
        executed = actions if self.options is None else self.options[ids, actions]
        timestep = self.envs.step(executed, env_ids=ids)
        next_inputs, options = self.actor.inputs(timestep.observation, ids)
        rewards = np.asarray(timestep.reward, dtype=np.float64)
        self.learners.observe(ids, obs, actions, rewards, next_inputs,
                              np.asarray(timestep.discount, dtype=np.float64))
        self._store(ids, next_inputs, options)
        self.returns[ids] += rewards
        self.steps[ids] += 1
        self.ended = ids[np.asarray(timestep.step_type) == int(dm_env.StepType.LAST)]
        return self.ended

    def episode_metrics(self, i: int) -> dict[str, Any]:
        return {"return": float(self.returns[i]), "steps": int(self.steps[i]),
                "epsilon": self.learners.epsilon(i)}

    def _store(self, ids: np.ndarray, inputs: np.ndarray, options: np.ndarray | None) -> None:
        k = len(self.active)
        if self.inputs is None:
            self.inputs = np.zeros((k, inputs.shape[1]), dtype=np.float32)
            if options is not None:
                self.options = np.zeros((k, options.shape[1]), dtype=np.int64)
        self.inputs[ids] = inputs
        if options is not None:
            self.options[ids] = options


def _fill_late(rows: list[list[dict[str, Any]]], recorder: GroupRecorder | None,
               final: bool) -> None:
    """Add the recorder's late columns to the rows they belong to."""
    if recorder is None:
        return
    for member, episode, columns in recorder.late_columns(final):
        row = rows[member][episode]
        wall = {name: row.pop(name) for name in WALL_TIME_COLUMNS if name in row}
        row.update({n: _python_scalar(v) for n, v in columns.items()}, **wall)  # wall time last


def _common_parent(members: Sequence[Member]) -> Path:
    parents = {m.out_dir.resolve().parent for m in members}
    return parents.pop() if len(parents) == 1 else members[0].out_dir
