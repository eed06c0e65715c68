"""Training: several learners (one method's training seeds, or one) trained together on a batch.

`train_group` trains member k of a group in environment k of a batch, through the episode
engine (`agents.episodes.play`): the members' learning is the engine's plan (each member's next
episode), its policy (the learners acting, exploring) and its hooks (learning from each
transition, recording each episode). A single run is a group of one. How the members see their
environments and what they record is a `GroupActor` and a `GroupRecorder`.

Outputs in each member's directory: ``metrics.csv`` (one row per episode), ``checkpoint.pt``
(everything needed to continue) and, at the end, ``learning_curve.png``. Every file is written
atomically. The checkpoint is the one record of progress: it holds the learner, the metrics rows
and the recorder's state in one file, so no kill can leave them out of step. ``metrics.csv`` is
a view of its rows, rewritten after each checkpoint and again on resume.

Exact resumption: a run of n episodes and a run of k episodes resumed to n write the same
``metrics.csv`` apart from the ``wall_time_s`` column. This needs every random source to be
restored: the learner's state (including its RNGs and replay buffer), the torch RNG, and the
environment's randomness, which ``dm_env`` has no API for: ``seed_env`` reseeds a member's
environment before each of its episodes from ``(seed, episode)``.
A checkpoint is only ever taken at a member's episode end. SIGINT and SIGTERM (while their
handlers are Python's, in the main thread) therefore stop a group gently: no member starts
another episode, every member finishes the one it plays, all are checkpointed, and then the
signal's own handler runs (the CLI's, or Python's KeyboardInterrupt), raising
`TrainingInterrupted`; the resumed group equals the uninterrupted one. A second signal, or a
KeyboardInterrupt raised some other way, stops at once and saves nothing: the periodic
checkpoints stand, and resume exactly too.

``tqdm`` is imported inside the function that uses it, and ``matplotlib`` only by
`agents.curves` when a curve is drawn, so the rest of the library imports with torch, numpy and
dm_env alone.
"""

from __future__ import annotations

import csv
import io
import signal
import threading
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
from agents.episodes import Episode, Hooks, play
from agents.files import atomic_write_text
from agents.seeds import episode_seed

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"
LEARNING_CURVE = "learning_curve.png"
WALL_TIME_COLUMNS = ("wall_time_s",)
"""Columns of metrics.csv that legitimately differ between otherwise identical runs."""
_FORMAT = "agents.training/2"
_CHECKPOINT_KEYS = ("format", "seed", "learner", "metrics", "elapsed_s", "torch_rng", "extra")


class Stateful(Protocol):
    """Something whose state a checkpoint can hold (tensors and plain data)."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class TrainingInterrupted(KeyboardInterrupt):
    """A group was interrupted by a signal and checkpointed at its members' episode ends:
    ``checkpoint`` is the checkpoint of a group of one, else the folder of the members'
    directories; ``episodes`` the fewest episodes a member's checkpoint holds."""

    def __init__(self, checkpoint: Path, episodes: int) -> None:
        super().__init__(f"checkpoint {checkpoint} saved after {episodes} episodes")
        self.checkpoint = checkpoint
        self.episodes = episodes


@dataclass(frozen=True)
class Schedule:
    """How long each member of a group trains, and how it keeps its records."""

    episodes: int
    """Episodes of every member, counting those of a resumed checkpoint."""
    checkpoint_every: int = 10
    """Checkpoint a member every this many of its episodes (0: at the end and on a signal)."""
    resume: bool = False
    """Continue each member from its checkpoint, if it has one; without it an existing
    checkpoint is an error."""
    progress: bool = True
    """Show one tqdm bar over every member's episodes."""
    rolling_window: int = 100
    """Episodes in the rolling success / return shown and plotted."""


def _save(out_dir: Path, seed: int, learner: Stateful, extra_state: Stateful | None,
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


def check_counts(**counts: tuple[Any, int]) -> None:
    """Raise ValueError unless every ``name=(value, low)`` is an integer >= low."""
    for name, (value, low) in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def _start(out_dir: Path, learner: Stateful, extra_state: Stateful | None, seed: int,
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


def _restore(path: Path, learner: Stateful, extra_state: Stateful | None,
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


# -- a group: several learners (one method's training seeds, or one) trained together --------

@dataclass(frozen=True)
class Member:
    """One member of a group: its run seed and its training directory."""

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

    ``envs`` is a batch of ``len(members)`` environments (`agents.episodes`). Each member plays
    its own episodes: before each, ``seed_env(envs, k, episode_seed(seed_k, episode))`` reseeds
    its environment, which is reset at once, so every member takes one environment step per
    batch step and learns on its own schedule. Each member's directory gets a complete run
    (checkpoint, metrics.csv, learning curve), and a member's rows are those of its seed alone
    (`GroupLearner`), whatever the others do; so is its resumption from its own checkpoint.
    Without ``schedule.resume`` an existing checkpoint is an error rather than overwritten.

    Raises:
      CheckpointError: a checkpoint is unreadable or belongs to another learner or seed.
      FileExistsError: a member's directory holds a checkpoint and ``schedule.resume`` is
        False.
      TrainingInterrupted: SIGINT or SIGTERM arrived; every member was checkpointed at an
        episode end (see the module's docstring).
      ValueError: a count out of range, or fewer episodes than a checkpoint holds.
    """
    if len(learners) != len(members):
        raise ValueError(f"{len(learners)} learners for {len(members)} members")
    records = _GroupRecords(members, learners, recorder, schedule)
    from tqdm.auto import tqdm

    bar = tqdm(total=len(members) * schedule.episodes, initial=sum(map(len, records.rows)),
               disable=not schedule.progress, unit="episode")
    signals = _GentleSignals()
    trainer = _Trainer(envs, learners, actor, records, seed_env, signals, bar)
    try:
        with signals:
            play(envs, trainer, trainer, (trainer,), trainer.reseed)
            if signals.caught is None:
                _fill_late(records.rows, recorder, final=True)
            records.save_all()
            signals.deliver()
    except KeyboardInterrupt as interrupt:
        if not signals.delivered:
            raise  # not at the members' episode ends: their periodic checkpoints stand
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
    """Each member's metrics rows, clock and checkpoint (started fresh, or resumed from its
    checkpoint)."""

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


class _Trainer(Hooks):
    """The members' learning as the engine sees it: member k plays in slot k. Its plan gives
    each member its next episode (none once it has played them all, or a signal came); as a
    policy the learners act, exploring, on the actor's inputs; as hooks they learn from every
    transition, and each ended episode becomes a row (and, when due, a checkpoint)."""

    def __init__(self, envs: Any, learners: GroupLearner, actor: GroupActor,
                 records: _GroupRecords, seed_env: Callable[[Any, int, int], None] | None,
                 signals: _GentleSignals, bar: Any) -> None:
        self.envs, self.learners, self.actor, self.records = envs, learners, actor, records
        self.seed_env, self.signals, self.bar = seed_env, signals, bar
        k = len(records.members)
        self.inputs: np.ndarray | None = None  # each member's latest learner input
        self.options: np.ndarray | None = None  # the environment action of each learner action
        self.taken = np.zeros(0, dtype=np.int64)  # the learner actions of the last step
        self.acted_on: np.ndarray | None = None  # the learner inputs they were chosen on
        self.returns = np.zeros(k)

    # -- the plan ----------------------------------------------------------------------------
    def next_episode(self, slot: int) -> Episode | None:
        done = len(self.records.rows[slot])
        if self.signals.caught is not None or done >= self.records.schedule.episodes:
            return None
        return Episode(episode_seed(self.records.members[slot].seed, done), slot, done)

    def reseed(self, slot: int, episode: Episode) -> None:
        if self.seed_env is not None:
            self.seed_env(self.envs, slot, episode.seed)

    # -- the policy --------------------------------------------------------------------------
    def start_slots(self, slots: np.ndarray, episodes: Sequence[Episode]) -> None:
        self.actor.start_slots(slots)

    def act_slots(self, observations: Any, slots: np.ndarray) -> np.ndarray:
        self.acted_on = self.inputs[slots]
        self.taken = self.actor.held(self.learners.act(self.acted_on, slots, explore=True), slots)
        return self.taken if self.options is None else self.options[slots, self.taken]

    # -- the hooks ---------------------------------------------------------------------------
    def started(self, slots: np.ndarray, episodes: Sequence[Episode],
                timestep: dm_env.TimeStep) -> None:
        self._keep(slots, *self.actor.inputs(timestep.observation, slots))
        self.returns[slots] = 0.0

    def stepped(self, slots: np.ndarray, actions: np.ndarray,
                timestep: dm_env.TimeStep) -> None:
        next_inputs, options = self.actor.inputs(timestep.observation, slots)
        rewards = np.asarray(timestep.reward, dtype=np.float64)
        self.learners.observe(slots, self.acted_on, self.taken, rewards, next_inputs,
                              np.asarray(timestep.discount, dtype=np.float64))
        self._keep(slots, next_inputs, options)
        self.returns[slots] += rewards

    def ended(self, slot: int, episode: Episode, steps: int) -> None:
        metrics = {"return": float(self.returns[slot]), "steps": steps,
                   "epsilon": self.learners.epsilon(slot)}
        self.records.add_episode(slot, metrics, self.envs)
        self.bar.update(1)
        self.bar.set_postfix(_postfix(self.records.rows[slot],
                                      self.records.schedule.rolling_window), refresh=False)

    def after_step(self, ended: np.ndarray) -> None:
        if self.signals.caught is None:  # stopping: the validations wait for the resumed run
            _fill_late(self.records.rows, self.records.recorder, final=False)
        self.records.checkpoint(ended)

    def _keep(self, slots: np.ndarray, inputs: np.ndarray, options: np.ndarray | None) -> None:
        k = len(self.returns)
        if self.inputs is None:
            self.inputs = np.zeros((k, inputs.shape[1]), dtype=np.float32)
            if options is not None:
                self.options = np.zeros((k, options.shape[1]), dtype=np.int64)
        self.inputs[slots] = inputs
        if options is not None:
            self.options[slots] = options


class _GentleSignals:
    """While training: SIGINT and SIGTERM, where Python handles them, ask the group to stop at
    its members' episode ends (`caught`); `deliver` then runs the signal's own handler. A
    second signal runs it at once. Outside the main thread (no signals reach it) a no-op."""

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.caught: tuple[int, Any] | None = None
        self.delivered = False
        self._previous: dict[int, Callable[[int, Any], Any]] = {}

    def __enter__(self) -> _GentleSignals:
        if threading.current_thread() is threading.main_thread():
            for number in self._SIGNALS:
                handler = signal.getsignal(number)
                if callable(handler):
                    self._previous[number] = handler
                    signal.signal(number, self._note)
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._restore()

    def _note(self, signum: int, frame: Any) -> None:
        if self.caught is not None:
            self._restore()
            signal.getsignal(signum)(signum, frame)
        self.caught = (signum, frame)

    def deliver(self) -> None:
        """Run the caught signal's own handler (it raises, e.g. KeyboardInterrupt)."""
        if self.caught is None:
            return
        self._restore()
        self.delivered = True
        signum, frame = self.caught
        signal.getsignal(signum)(signum, frame)
        raise KeyboardInterrupt(signal.Signals(signum).name)  # its handler let the run go on

    def _restore(self) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous = {}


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
