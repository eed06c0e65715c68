"""Training on a toy corridor (a single run is a group of one): learning, exact resumption,
signals, damaged checkpoints."""

from __future__ import annotations

import csv
import dataclasses
import os
import re
import signal

import dm_env
import numpy as np
import pytest
import torch

from agents import training as training_module
from agents.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from agents.curves import rolling_mean
from agents.dqn import DQNConfig
from agents.ensemble import StackedEnsemble
from agents.group import DQNGroup, ViewActor
from agents.policy import FlatView
from agents.training import (
    WALL_TIME_COLUMNS,
    Member,
    Schedule,
    TrainingInterrupted,
    train_group,
)


class Corridors:
    """A batch of corridors, cells 0..length-1, each start uniform in {0, 1, 2}; action 1 steps
    right, 0 left. Reaching the last cell ends the episode with reward +1 (discount 0); every
    other step costs 0.01; after ``time_limit`` steps the episode is truncated (discount 1).
    ``signal_at``: this process gets SIGINT at these steps of the batch (counting every
    slot's)."""

    def __init__(self, n: int = 1, length: int = 6, time_limit: int = 20,
                 signal_at: tuple[int, ...] = ()) -> None:
        self.num_envs, self.length, self.time_limit, self.signal_at = n, length, time_limit, \
            signal_at
        self.rng = [np.random.default_rng(12345) for _ in range(n)]
        self.position, self.t = np.zeros(n, dtype=int), np.zeros(n, dtype=int)
        self.reached = np.zeros(n, dtype=bool)
        self.total_steps = 0

    def reset(self, env_ids) -> dm_env.TimeStep:
        ids = np.asarray(env_ids)
        self.position[ids] = [self.rng[i].integers(0, 3) for i in ids]
        self.t[ids], self.reached[ids] = 0, False
        n = len(ids)
        return dm_env.TimeStep(np.zeros(n, dtype=int), np.zeros(n), np.ones(n),
                               self._observation(ids))

    def step(self, actions, env_ids) -> dm_env.TimeStep:
        ids = np.asarray(env_ids)
        self.total_steps += len(ids)
        if any(self.total_steps - len(ids) < at <= self.total_steps for at in self.signal_at):
            os.kill(os.getpid(), signal.SIGINT)
        moved = self.position[ids] + np.where(np.asarray(actions) == 1, 1, -1)
        self.position[ids] = np.clip(moved, 0, self.length - 1)
        self.t[ids] += 1
        reached = self.position[ids] == self.length - 1
        self.reached[ids] = reached
        last = reached | (self.t[ids] >= self.time_limit)
        return dm_env.TimeStep(np.where(last, 2, 1), np.where(reached, 1.0, -0.01),
                               np.where(reached, 0.0, 1.0), self._observation(ids))

    def _observation(self, ids) -> dict[str, np.ndarray]:
        return {"position": np.eye(self.length, dtype=np.float32)[self.position[ids]]}


def seed_corridor(envs: Corridors, member: int, seed: int) -> None:
    envs.rng[member] = np.random.default_rng(seed)


class Success:
    """A recorder: each episode's success, and (as a validating recorder would) a count of the
    episodes it saw, kept in the checkpoint."""

    def __init__(self, members: int = 1) -> None:
        self.seen = [0] * members

    def episode_end(self, member: int, envs: Corridors) -> dict[str, bool]:
        self.seen[member] += 1
        return {"success": bool(envs.reached[member])}

    def late_columns(self, final: bool) -> list:
        return []

    def state_dict(self, member: int) -> dict[str, int]:
        return {"seen": self.seen[member]}

    def load_state_dict(self, member: int, state: dict[str, int]) -> None:
        self.seen[member] = state["seen"]


CONFIG = DQNConfig(
    learning_rate=2e-3, hidden_sizes=(32,), batch_size=32, gamma=0.95, buffer_capacity=2000,
    learning_starts=64, epsilon_decay_steps=300, epsilon_end=0.02, target_update_interval=25,
    beta_anneal_steps=600, seed=1,
)  # fmt: skip


@pytest.fixture(autouse=True)
def _single_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _train(out_dir, episodes, *, resume=False, envs=None, config=CONFIG, seed=5,
           recorder=None, actor=None, learner=None, every=2):
    return train_group(
        envs or Corridors(), learner or DQNGroup(6, 2, [config]), [Member(seed, out_dir)],
        Schedule(episodes, checkpoint_every=every, resume=resume, progress=False),
        actor or ViewActor(FlatView()), recorder or Success(), seed_env=seed_corridor,
    )[0]


def _metrics_without_wall_time(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [
            {k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in csv.DictReader(f)
        ]


def _greedy(group: DQNGroup, inputs: np.ndarray) -> list[int]:
    return group.act(inputs, np.zeros(len(inputs), dtype=np.int64)).tolist()


def test_dqn_learns_the_corridor(tmp_path):
    group = DQNGroup(6, 2, [CONFIG])
    rows = _train(tmp_path, 60, learner=group, every=0)
    assert group.state_dict(0)["counters"]["env_steps"] < 800  # "a few hundred steps"
    assert _greedy(group, np.eye(6, dtype=np.float32)[:5]) == [1, 1, 1, 1, 1]
    assert all(r["success"] for r in rows[-10:])
    assert (tmp_path / "metrics.csv").is_file() and (tmp_path / "learning_curve.png").is_file()
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0]
    assert header == "episode,return,steps,epsilon,success,wall_time_s"


class Constant:
    """Stacked sub-agents that always prefer ``action``."""

    def __init__(self, action: int) -> None:
        self.q = np.eye(2)[action]

    def q_values(self, obs: np.ndarray, members: np.ndarray, block_rows: int) -> np.ndarray:
        return np.tile(self.q, (len(obs), 1))


def _ensemble(min_control_steps: int = 1) -> StackedEnsemble:
    return StackedEnsemble([Constant(0), Constant(1)], [FlatView()] * 2, FlatView(), False,
                           min_control_steps=min_control_steps)


def test_an_ensembles_main_agent_learns_which_sub_agent_to_follow(tmp_path):
    group, actor = DQNGroup(6, 2, [CONFIG]), _ensemble()
    _train(tmp_path, 60, learner=group, actor=actor, every=0)
    inputs, proposals = actor.inputs({"position": np.eye(6, dtype=np.float32)[[2]]},
                                     np.zeros(1, dtype=np.int64))
    assert proposals.tolist() == [[0, 1]] and _greedy(group, inputs) == [1]  # goes right


def test_resumed_run_equals_uninterrupted(tmp_path):
    config = dataclasses.replace(CONFIG, learning_starts=16)
    full = _train(tmp_path / "full", 8, config=config)
    _train(tmp_path / "split", 3, config=config)
    resumed = _train(tmp_path / "split", 8, resume=True, config=config)
    assert [r["return"] for r in full] == [r["return"] for r in resumed]
    expected = _metrics_without_wall_time(tmp_path / "full" / "metrics.csv")
    assert _metrics_without_wall_time(tmp_path / "split" / "metrics.csv") == expected
    assert len(expected) == 8 and sum(r["steps"] for r in full) > 16  # updates did happen
    states = [load_checkpoint(tmp_path / name / "checkpoint.pt") for name in ("full", "split")]
    assert states[0]["learner"]["counters"] == states[1]["learner"]["counters"]
    assert states[0]["extra"] == states[1]["extra"] == {"seen": 8}


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler during the test, whatever the runner was started with: a
    shell's background job starts with SIGINT ignored, and training then rightly ignores it."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.usefixtures("python_sigint")
def test_a_signal_stops_at_the_episode_end_and_resumes_exactly(tmp_path):
    """SIGINT mid-episode: the episode is finished, then checkpointed, so nothing of it is
    played twice."""
    full = _train(tmp_path / "full", 12)
    with pytest.raises(TrainingInterrupted) as info:
        _train(tmp_path / "cut", 12, envs=Corridors(signal_at=(70,)))
    state = load_checkpoint(tmp_path / "cut" / "checkpoint.pt")
    done = len(state["metrics"])
    assert (info.value.checkpoint, info.value.episodes) == (tmp_path / "cut" / "checkpoint.pt",
                                                            done)
    assert 0 < done < 12
    assert state["learner"]["counters"]["env_steps"] == sum(r["steps"] for r in full[:done]) \
        >= 70
    assert len(_metrics_without_wall_time(tmp_path / "cut" / "metrics.csv")) == done
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # given back
    _train(tmp_path / "cut", 12, resume=True)
    assert _metrics_without_wall_time(tmp_path / "cut" / "metrics.csv") == \
        _metrics_without_wall_time(tmp_path / "full" / "metrics.csv")


@pytest.mark.usefixtures("python_sigint")
def test_a_second_signal_stops_at_once_and_saves_nothing_new(tmp_path):
    with pytest.raises(KeyboardInterrupt) as info:
        _train(tmp_path, 12, envs=Corridors(signal_at=(70, 72)), every=3)
    assert not isinstance(info.value, TrainingInterrupted)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert len(load_checkpoint(tmp_path / "checkpoint.pt")["metrics"]) % 3 == 0  # periodic


def test_a_keyboard_interrupt_not_by_signal_saves_nothing_new(tmp_path, monkeypatch):
    """Raised anywhere in a step, it may leave a learner half-updated: the periodic checkpoint
    stands."""
    observe = DQNGroup.observe
    calls = []

    def interrupted(self, *args):
        calls.append(1)
        if len(calls) == 70:
            raise KeyboardInterrupt
        observe(self, *args)

    monkeypatch.setattr(DQNGroup, "observe", interrupted)
    with pytest.raises(KeyboardInterrupt) as info:
        _train(tmp_path, 12, every=3)
    assert not isinstance(info.value, TrainingInterrupted)
    assert len(load_checkpoint(tmp_path / "checkpoint.pt")["metrics"]) % 3 == 0


def test_existing_checkpoint_needs_resume(tmp_path):
    _train(tmp_path, 1)
    with pytest.raises(FileExistsError, match="resume=True"):
        _train(tmp_path, 2)


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), "truncated or"),
        (lambda p: p.write_bytes(b"\x00garbage" * 100), "truncated or corrupted"),
        (lambda p: p.write_bytes(b""), "truncated or corrupted"),
        (lambda p: save_checkpoint(p, {"format": "x"}), "format 'x' is not"),
        (lambda p: save_checkpoint(p, {"format": load_checkpoint(p)["format"]}), "missing entries"),
        (lambda p: p.unlink(), "does not exist"),
    ],
)
def test_damaged_checkpoint_raises_checkpoint_error_naming_file(tmp_path, damage, message):
    _train(tmp_path, 2)
    path = tmp_path / "checkpoint.pt"
    damage(path)
    with pytest.raises(CheckpointError, match=message) as info:
        if path.exists():
            _train(tmp_path, 4, resume=True)
        else:
            load_checkpoint(path)
    assert str(path) in str(info.value)


def test_checkpoint_of_another_learner_or_seed(tmp_path):
    _train(tmp_path, 2)
    other = dataclasses.replace(CONFIG, hidden_sizes=(8, 8))
    with pytest.raises(CheckpointError, match="does not match this learner") as info:
        _train(tmp_path, 4, resume=True, config=other)
    assert str(tmp_path / "checkpoint.pt") in str(info.value)
    with pytest.raises(CheckpointError, match="seed 5, not 6"):
        _train(tmp_path, 4, resume=True, seed=6)


def test_rolling_mean():
    np.testing.assert_allclose(rolling_mean(np.array([1.0, 3.0, 5.0, 7.0]), 2), [1, 2, 4, 6])


class Killed(BaseException):
    """Stands for SIGKILL: nothing catches it."""


def test_the_recorders_state_is_checkpointed_with_the_learner(tmp_path, monkeypatch):
    write_metrics = training_module._write_metrics

    def killed_after_the_checkpoint(path, rows):
        if len(rows) == 4:
            raise Killed
        write_metrics(path, rows)

    monkeypatch.setattr(training_module, "_write_metrics", killed_after_the_checkpoint)
    with pytest.raises(Killed):
        _train(tmp_path, 8)
    monkeypatch.undo()
    assert len(_metrics_without_wall_time(tmp_path / "metrics.csv")) == 2  # behind the checkpoint
    recorder = Success()
    rows = _train(tmp_path, 4, resume=True, recorder=recorder)
    assert len(rows) == 4 and recorder.seen == [4]  # restored with the checkpoint's 4 episodes
    assert len(_metrics_without_wall_time(tmp_path / "metrics.csv")) == 4  # and rewritten


def test_fewer_episodes_than_the_checkpoint_holds_are_refused(tmp_path):
    _train(tmp_path, 4)
    with pytest.raises(ValueError, match=r"asked for 2 episodes, but the checkpoint .* already "
                                         r"holds 4; ask for at least 4"):
        _train(tmp_path, 2, resume=True)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"episodes": 0}, "episodes must be an integer >= 1, got 0"),
    ({"checkpoint_every": -5}, "checkpoint_every must be an integer >= 0, got -5"),
    ({"checkpoint_every": 2.5}, "checkpoint_every must be an integer >= 0, got 2.5"),
])
def test_counts_out_of_range_are_refused(tmp_path, kwargs, message):
    arguments = {"episodes": 2, **kwargs}
    episodes = arguments.pop("episodes")
    with pytest.raises(ValueError, match=re.escape(message)):
        train_group(Corridors(), DQNGroup(6, 2, [CONFIG]), [Member(0, tmp_path)],
                    Schedule(episodes, progress=False, **arguments), ViewActor(FlatView()))
    assert list(tmp_path.iterdir()) == []


def test_a_held_ensemble_starts_every_episode_free(tmp_path):
    """The actor's `start_slots` frees the choice the last episode held."""
    group = DQNGroup(6, 2, [CONFIG])
    credited: list[int] = []
    observe = group.observe

    def recording(members, obs, actions, *rest):
        credited.extend(actions.tolist())
        observe(members, obs, actions, *rest)

    group.observe = recording
    rows = _train(tmp_path, 12, learner=group, actor=_ensemble(min_control_steps=50))
    episodes, at = [], 0
    for row in rows:
        episodes.append(credited[at:at + row["steps"]])
        at += row["steps"]
    assert all(len(set(episode)) == 1 for episode in episodes)  # held for the whole episode
    assert len({episode[0] for episode in episodes}) == 2  # yet chosen afresh in each
