"""The generic training loop on a toy corridor: learning, exact resumption, damaged checkpoints."""

from __future__ import annotations

import csv
import dataclasses
import re

import dm_env
import numpy as np
import pytest
import torch
from dm_env import specs

from agents import training as training_module
from agents.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from agents.curves import rolling_mean
from agents.dqn import DQNAgent, DQNConfig
from agents.ensemble import EnsembleAgent
from agents.policy import FlatView
from agents.training import (
    WALL_TIME_COLUMNS,
    EpisodeHooks,
    Schedule,
    TrainingInterrupted,
    train,
)


class Corridor(dm_env.Environment):
    """Cells 0..length-1, start uniformly in {0, 1, 2}; action 1 steps right, 0 left.

    Reaching the last cell ends the episode with reward +1 (discount 0); every other step
    costs 0.01; after ``time_limit`` steps the episode is truncated (discount 1).
    """

    def __init__(self, length: int = 6, time_limit: int = 20, interrupt_at: int | None = None):
        self.length, self.time_limit, self.interrupt_at = length, time_limit, interrupt_at
        self.rng = np.random.default_rng(12345)
        self.total_steps = 0
        self.reached = False

    def reset(self) -> dm_env.TimeStep:
        self.position, self.t, self.reached = int(self.rng.integers(0, 3)), 0, False
        return dm_env.restart(self._observation())

    def step(self, action: int) -> dm_env.TimeStep:
        self.total_steps += 1
        if self.total_steps == self.interrupt_at:
            raise KeyboardInterrupt
        self.position = min(max(self.position + (1 if action == 1 else -1), 0), self.length - 1)
        self.t += 1
        if self.position == self.length - 1:
            self.reached = True
            return dm_env.termination(1.0, self._observation())
        if self.t >= self.time_limit:
            return dm_env.truncation(-0.01, self._observation())
        return dm_env.transition(-0.01, self._observation())

    def _observation(self) -> dict[str, np.ndarray]:
        return {"position": np.eye(self.length, dtype=np.float32)[self.position]}

    def observation_spec(self) -> dict[str, specs.Array]:
        return {"position": specs.Array((self.length,), np.float32, "position")}

    def action_spec(self) -> specs.DiscreteArray:
        return specs.DiscreteArray(2)


def seed_corridor(env: Corridor, seed: int) -> None:
    env.rng = np.random.default_rng(seed)


def success(env: Corridor) -> dict[str, bool]:
    return {"success": env.reached}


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


def _run(out_dir, episodes, *, resume=False, env=None, config=CONFIG):
    return train(
        env or Corridor(), DQNAgent(6, 2, config),
        Schedule(episodes, checkpoint_every=2, resume=resume, progress=False), out_dir=out_dir,
        hooks=EpisodeHooks(episode_info=success, seed_env=seed_corridor), seed=5,
    )  # fmt: skip


def _metrics_without_wall_time(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [
            {k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in csv.DictReader(f)
        ]


def test_dqn_learns_the_corridor(tmp_path):
    env, agent = Corridor(), DQNAgent(6, 2, CONFIG)
    rows = train(
        env, agent, Schedule(45, progress=False), out_dir=tmp_path,
        hooks=EpisodeHooks(episode_info=success, seed_env=seed_corridor),
    )  # fmt: skip
    assert agent.counters.env_steps < 800  # "a few hundred steps"
    greedy = [agent.act(np.eye(6, dtype=np.float32)[p]) for p in range(5)]
    assert greedy == [1, 1, 1, 1, 1]
    assert all(r["success"] for r in rows[-10:])
    assert (tmp_path / "metrics.csv").is_file() and (tmp_path / "learning_curve.png").is_file()
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0]
    assert header == "episode,return,steps,epsilon,success,wall_time_s"


class Constant:
    """A sub-agent that always prefers ``action``."""

    def __init__(self, action: int) -> None:
        self.q = np.eye(2)[action]

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return np.tile(self.q, (len(obs), 1))


def test_ensemble_main_agent_learns_which_sub_agent_to_follow(tmp_path):
    main = DQNAgent(6, 2, CONFIG)
    ensemble = EnsembleAgent(main, [Constant(0), Constant(1)], [FlatView()] * 2, FlatView())
    train(
        Corridor(), main, Schedule(45, progress=False), out_dir=tmp_path,
        hooks=EpisodeHooks(flatten=ensemble.main_input, act=ensemble.explore_act,
                           episode_info=success, seed_env=seed_corridor,
                           begin_episode=ensemble.reset),
    )  # fmt: skip
    obs = {"position": np.eye(6, dtype=np.float32)[2]}
    assert ensemble.choose(obs) == (1, 1)  # follows the sub-agent that goes right


def test_resumed_run_equals_uninterrupted(tmp_path):
    config = dataclasses.replace(CONFIG, learning_starts=16)
    full = _run(tmp_path / "full", 8, config=config)
    _run(tmp_path / "split", 3, config=config)
    resumed = _run(tmp_path / "split", 8, resume=True, config=config)
    assert [r["return"] for r in full] == [r["return"] for r in resumed]
    expected = _metrics_without_wall_time(tmp_path / "full" / "metrics.csv")
    assert _metrics_without_wall_time(tmp_path / "split" / "metrics.csv") == expected
    assert len(expected) == 8 and sum(r["steps"] for r in full) > 16  # updates did happen
    for name in ("full", "split"):  # identical learner state at the end, too
        state = load_checkpoint(tmp_path / name / "checkpoint.pt")
        assert (
            state["learner"]["counters"]
            == load_checkpoint(tmp_path / "full" / "checkpoint.pt")["learner"]["counters"]
        )


def test_keyboard_interrupt_checkpoints_and_reraises(tmp_path):
    with pytest.raises(TrainingInterrupted) as info:
        _run(tmp_path, 50, env=Corridor(interrupt_at=70))
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    done = len(state["metrics"])
    assert (info.value.checkpoint, info.value.episodes) == (tmp_path / "checkpoint.pt", done)
    assert done >= 1 and state["learner"]["counters"]["env_steps"] == 69
    assert len(_metrics_without_wall_time(tmp_path / "metrics.csv")) == done
    rows = _run(tmp_path, done + 2, resume=True)
    assert [r["episode"] for r in rows] == list(range(done + 2))


def test_existing_checkpoint_needs_resume(tmp_path):
    _run(tmp_path, 1)
    with pytest.raises(FileExistsError, match="resume=True"):
        _run(tmp_path, 2)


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
    _run(tmp_path, 2)
    path = tmp_path / "checkpoint.pt"
    damage(path)
    with pytest.raises(CheckpointError, match=message) as info:
        if path.exists():
            _run(tmp_path, 4, resume=True)
        else:
            load_checkpoint(path)
    assert str(path) in str(info.value)


def test_checkpoint_of_another_learner_or_seed(tmp_path):
    _run(tmp_path, 2)
    other = dataclasses.replace(CONFIG, hidden_sizes=(8, 8))
    with pytest.raises(CheckpointError, match="does not match this learner") as info:
        _run(tmp_path, 4, resume=True, config=other)
    assert str(tmp_path / "checkpoint.pt") in str(info.value)
    with pytest.raises(CheckpointError, match="seed 5, not 6"):
        train(Corridor(), DQNAgent(6, 2, CONFIG), Schedule(4, resume=True, progress=False),
              out_dir=tmp_path, seed=6)  # fmt: skip


def test_rolling_mean():
    np.testing.assert_allclose(rolling_mean(np.array([1.0, 3.0, 5.0, 7.0]), 2), [1, 2, 4, 6])


class Counter:
    """Extra state for `train`: counts the episodes it saw, like a validating callback."""

    def __init__(self) -> None:
        self.seen = 0

    def __call__(self, env: Corridor) -> dict[str, bool]:
        self.seen += 1
        return success(env)

    def state_dict(self) -> dict[str, int]:
        return {"seen": self.seen}

    def load_state_dict(self, state: dict[str, int]) -> None:
        self.seen = state["seen"]


class Killed(BaseException):
    """Stands for SIGKILL: nothing catches it."""


def test_extra_state_is_checkpointed_with_the_learner(tmp_path, monkeypatch):
    write_metrics = training_module._write_metrics

    def killed_after_the_checkpoint(path, rows):
        if len(rows) == 4:
            raise Killed
        write_metrics(path, rows)

    def run(episodes: int, counter: Counter, resume: bool = False) -> list[dict]:
        return train(Corridor(), DQNAgent(6, 2, CONFIG),
                     Schedule(episodes, checkpoint_every=2, resume=resume, progress=False),
                     out_dir=tmp_path, extra_state=counter, seed=5,
                     hooks=EpisodeHooks(episode_info=counter, seed_env=seed_corridor))

    monkeypatch.setattr(training_module, "_write_metrics", killed_after_the_checkpoint)
    with pytest.raises(Killed):
        run(8, Counter())
    monkeypatch.undo()
    assert len(_metrics_without_wall_time(tmp_path / "metrics.csv")) == 2  # behind the checkpoint
    counter = Counter()
    rows = run(4, counter, resume=True)
    assert len(rows) == 4 and counter.seen == 4  # restored with the checkpoint's 4 episodes
    assert len(_metrics_without_wall_time(tmp_path / "metrics.csv")) == 4  # and rewritten
    with pytest.raises(CheckpointError, match="holds extra state, unlike this run"):
        _run(tmp_path, 6, resume=True)


def test_fewer_episodes_than_the_checkpoint_holds_are_refused(tmp_path):
    _run(tmp_path, 4)
    with pytest.raises(ValueError, match=r"asked for 2 episodes, but the checkpoint .* already "
                                         r"holds 4; ask for at least 4"):
        _run(tmp_path, 2, resume=True)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"episodes": 0}, "episodes must be an integer >= 1, got 0"),
    ({"checkpoint_every": -5}, "checkpoint_every must be an integer >= 0, got -5"),
    ({"checkpoint_every": 2.5}, "checkpoint_every must be an integer >= 0, got 2.5"),
])
def test_counts_out_of_range_are_refused(tmp_path, kwargs, message):
    arguments = {"episodes": 2, **kwargs}
    episodes = arguments.pop("episodes")
    with pytest.raises(ValueError, match=re.escape(message)):
        train(Corridor(), DQNAgent(6, 2, CONFIG),
              Schedule(episodes, progress=False, **arguments), out_dir=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_a_held_ensemble_starts_every_episode_free(tmp_path):
    """`EpisodeHooks.begin_episode` frees the choice the last episode held."""

    ensemble = EnsembleAgent(DQNAgent(6, 2, CONFIG), [Constant(0), Constant(1)],
                             [FlatView()] * 2, FlatView(), min_control_steps=50)
    firsts = []

    def act(observation):
        step = ensemble.explore_act(observation)
        if ensemble.hold._steps[0] == 1:  # the first step of a new choice
            firsts.append(step[1])
        return step

    train(Corridor(), ensemble.main, Schedule(6, progress=False), out_dir=tmp_path,
          hooks=EpisodeHooks(flatten=ensemble.main_input, act=act, seed_env=seed_corridor,
                             begin_episode=ensemble.reset))
    assert len(firsts) == 6  # one free choice per episode, held for the whole episode
