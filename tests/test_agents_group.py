"""Several seeds' learners as one batched computation: independence, checkpoints, the loop."""

from __future__ import annotations

import dataclasses
import itertools
import os
import signal

import dm_env
import numpy as np
import pytest
import torch

from agents import training as training_module
from agents.checkpoint import load_checkpoint
from agents.config import DQNConfig
from agents.dqn import DQNAgent
from agents.ensemble import ControlHold
from agents.group import DQNGroup, ViewActor
from agents.networks import DuelingQNetwork, StackedQNetworks, build_q_network
from agents.policy import FlatView
from agents.training import Member, Schedule, TrainingInterrupted, train_group

CONFIG = DQNConfig(learning_starts=100, batch_size=32, train_frequency=2,
                   target_update_interval=20, hidden_sizes=(16, 16), buffer_capacity=500)
OBS, ACTIONS = 6, 3


def _configs(seeds, **changes):
    return [dataclasses.replace(CONFIG, seed=s, **changes) for s in seeds]


def _feed(group: DQNGroup, steps: int, stream_seeds) -> None:
    """Each member its own stream of random transitions (from its stream seed), acting with
    exploration, so acting, storing and updating all run."""
    rngs = [np.random.default_rng(s) for s in stream_seeds]
    members = np.arange(len(group))
    obs = np.stack([r.normal(size=OBS) for r in rngs]).astype(np.float32)
    for _ in range(steps):
        actions = group.act(obs, members, explore=True)
        nxt = np.stack([r.normal(size=OBS) for r in rngs]).astype(np.float32)
        rewards = obs[:, 0] * (actions == 1)
        group.observe(members, obs, actions, rewards, nxt, np.ones(len(group)))
        obs = nxt


def _equal_states(a: dict, b: dict) -> bool:
    return (all(torch.equal(a["online"][k], b["online"][k]) for k in a["online"])
            and all(torch.equal(a["target"][k], b["target"][k]) for k in a["target"])
            and a["counters"] == b["counters"] and a["rng"] == b["rng"])


@pytest.mark.parametrize("dueling", [False, True])
def test_a_member_computes_the_same_bits_whoever_shares_its_group(dueling):
    runs = []
    for others in ((11, 12), (21, 22)):
        group = DQNGroup(OBS, ACTIONS, _configs((3, *others), dueling=dueling))
        _feed(group, 400, (3, *others))
        runs.append(group.state_dict(0))
    assert runs[0]["counters"]["updates"] > 100
    assert _equal_states(*runs)


def test_adam_in_a_loop_steps_the_bits_foreach_steps():
    """A group of one steps Adam in a loop (cheaper for one tensor), a larger group with
    foreach: the same arithmetic, so a group of one forced to foreach ends in the same bits."""
    loop, forced = (DQNGroup(OBS, ACTIONS, _configs((3,))) for _ in range(2))
    assert loop.optimizer.defaults["foreach"] is False
    assert DQNGroup(OBS, ACTIONS, _configs((3, 11))).optimizer.defaults["foreach"] is True
    forced.optimizer.param_groups[0]["foreach"] = True
    for group in (loop, forced):
        _feed(group, 400, (3,))
    mine, theirs = loop.state_dict(0), forced.state_dict(0)
    assert mine["counters"]["updates"] > 100
    assert _equal_states(mine, theirs) and _equal_adam(mine, theirs)


def test_the_stacked_weights_are_views_of_the_rows_adam_steps():
    group = DQNGroup(OBS, ACTIONS, _configs((3, 11)))
    rows = group._flat_params
    assert all(p.untyped_storage().data_ptr() == rows[0].untyped_storage().data_ptr()
               for p in group.online.params)
    before = [p.clone() for p in group.online.params]
    with torch.no_grad():
        rows[1].add_(1.0)
    assert all(torch.equal(p[0], b[0]) and torch.equal(p[1], b[1] + 1.0)
               for p, b in zip(group.online.params, before, strict=True))


def test_members_out_of_step_are_masked_out_of_an_update_not_left_out():
    """A member resumed at another point is due at other steps; seed 3 is not affected."""
    ahead = DQNGroup(OBS, ACTIONS, _configs((7,)))
    _feed(ahead, 301, (7,))  # an odd count: its updates fall on the other steps
    runs = []
    for first_state in (None, ahead.state_dict(0)):
        group = DQNGroup(OBS, ACTIONS, _configs((7, 3)))
        if first_state is not None:
            group.load_state_dict(0, first_state)
        _feed(group, 400, (8, 3))
        runs.append(group.state_dict(1))
    assert _equal_states(*runs)


def _equal_adam(a: dict, b: dict) -> bool:
    adam, other = a["optimizer"]["state"], b["optimizer"]["state"]
    return set(adam) == set(other) and all(
        torch.equal(adam[j][key], other[j][key]) for j in adam
        for key in ("step", "exp_avg", "exp_avg_sq"))


def test_a_group_of_one_is_the_single_agent_bit_for_bit():
    """`DQNAgent` fed one transition at a time and a `DQNGroup` of one fed the same rows end
    in the same bits: weights, target, Adam state, counters, exploration and replay."""
    agent = DQNAgent(OBS, ACTIONS, _configs((3,))[0])
    group = DQNGroup(OBS, ACTIONS, _configs((3,)))
    rng = np.random.default_rng(0)
    obs = rng.normal(size=OBS).astype(np.float32)
    for _ in range(500):
        action = agent.act(obs, explore=True)
        assert group.act(obs[None], np.array([0]), explore=True).tolist() == [action]
        nxt = rng.normal(size=OBS).astype(np.float32)
        reward = float(obs[0] * (action == 1))
        loss = agent.observe(obs, action, reward, nxt, 1.0)
        losses = group.observe(np.array([0]), obs[None], np.array([action]),
                               np.array([reward]), nxt[None], np.ones(1))
        assert (loss is None and np.isnan(losses[0])) or loss == losses[0]
        obs = nxt
    mine, single = group.state_dict(0), agent.state_dict()
    assert mine["counters"] == single["counters"] and mine["counters"]["updates"] > 150
    assert _equal_states(mine, single) and _equal_adam(mine, single)
    assert all(torch.equal(mine["buffer"][k], single["buffer"][k])
               for k in ("obs", "actions", "rewards", "priorities"))


def test_a_member_not_due_keeps_its_weights_and_adam_state():
    """Masked out of an update: no weight, moment or step count of member 1 moves, while
    member 0 takes its Adam step."""
    group = DQNGroup(OBS, ACTIONS, _configs((1, 2)))
    _feed(group, 300, (1, 2))
    before = [group.state_dict(k) for k in range(2)]
    group.update(np.array([True, False]))
    after = [group.state_dict(k) for k in range(2)]
    assert _equal_states(before[1], after[1]) and _equal_adam(before[1], after[1])
    assert not torch.equal(before[0]["online"]["0.weight"], after[0]["online"]["0.weight"])
    assert after[0]["optimizer"]["state"][0]["step"] == before[0]["optimizer"]["state"][0][
        "step"] + 1


def test_a_checkpoint_of_a_torch_adam_agent_loads():
    """A state whose optimizer entry is a plain ``torch.optim.Adam`` over the network's
    parameters (what agents saved before the group stepped them) restores weights, moments and
    step counts, and comes back out the same."""
    config = _configs((4,))[0]
    torch.manual_seed(0)
    network = build_q_network(OBS, ACTIONS, config.hidden_sizes, config.dueling)
    adam = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    for _ in range(3):
        for p in network.parameters():
            p.grad = torch.randn_like(p)
        adam.step()
    state = DQNAgent(OBS, ACTIONS, config).state_dict()
    state.update(online=network.state_dict(), target=network.state_dict(),
                 optimizer=adam.state_dict())
    agent = DQNAgent(OBS, ACTIONS, config)
    agent.load_state_dict(state)
    again = agent.state_dict()
    assert _equal_states(state, again) and _equal_adam(state, again)
    assert again["optimizer"]["state"][0]["step"] == 3
    _feed(agent.group, 150, (4,))  # and it trains on from there
    assert agent.counters.updates > 0


def test_a_members_state_is_a_single_agents_and_comes_back_unchanged():
    group = DQNGroup(OBS, ACTIONS, _configs((1, 2)))
    _feed(group, 300, (1, 2))
    state = group.state_dict(1)
    agent = DQNAgent(OBS, ACTIONS, _configs((2,))[0])
    agent.load_state_dict(state)  # today's format: a single agent resumes it
    fresh = DQNGroup(OBS, ACTIONS, _configs((5, 2)))
    fresh.load_state_dict(1, agent.state_dict())
    again = fresh.state_dict(1)
    assert _equal_states(state, again) and _equal_adam(state, again)


def test_configs_of_one_group_may_differ_only_in_their_seed():
    with pytest.raises(ValueError, match="only in their seed"):
        DQNGroup(OBS, ACTIONS, [CONFIG, dataclasses.replace(CONFIG, learning_rate=1e-2)])


@pytest.mark.parametrize("dueling", [False, True])
def test_stacked_networks_score_as_each_network_does(dueling):
    torch.manual_seed(0)
    networks = [build_q_network(OBS, ACTIONS, (16, 8), dueling) for _ in range(3)]
    stacked = StackedQNetworks(networks)
    obs = np.random.default_rng(1).normal(size=(70, OBS)).astype(np.float32)
    members = np.random.default_rng(2).integers(0, 3, 70)
    values = stacked.q_values(obs, members)
    with torch.no_grad():
        for i, member in enumerate(members):
            expected = networks[member](torch.from_numpy(obs[i:i + 1]))[0].numpy()
            np.testing.assert_allclose(values[i], expected, rtol=1e-5, atol=1e-6)
    # A row's values do not depend on the other rows scored with it.
    alone = stacked.q_values(obs[members == 2][:5], np.full(5, 2))
    assert np.array_equal(alone, values[members == 2][:5])
    assert isinstance(networks[0], DuelingQNetwork) == dueling


def test_stacking_an_unknown_layer_is_refused():
    with pytest.raises(TypeError, match="cannot stack a Tanh"):
        StackedQNetworks([torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.Tanh())])


# -- the loop ---------------------------------------------------------------------------------
class Corridors:
    """A batch of corridors (cells 0..5; action 1 steps right): reaching the end pays +1 and
    ends the episode, every other step costs 0.01, 12 steps truncate it."""

    length, limit = 6, 12

    def __init__(self, n: int, signal_at: int | None = None) -> None:
        self.num_envs, self.signal_at, self.steps = n, signal_at, 0
        self.random = [np.random.RandomState(0) for _ in range(n)]
        self.position, self.t = np.zeros(n, dtype=int), np.zeros(n, dtype=int)

    def reset(self, env_ids) -> dm_env.TimeStep:
        ids = np.asarray(env_ids)
        self.position[ids] = [self.random[i].randint(0, 3) for i in ids]
        self.t[ids] = 0
        n = len(ids)
        return dm_env.TimeStep(np.zeros(n, dtype=int), np.zeros(n), np.ones(n),
                               self._observation(ids))

    def step(self, actions, env_ids) -> dm_env.TimeStep:
        self.steps += 1
        if self.steps == self.signal_at:  # this process gets SIGTERM in batch step signal_at
            os.kill(os.getpid(), signal.SIGTERM)
        ids = np.asarray(env_ids)
        moved = self.position[ids] + np.where(np.asarray(actions) == 1, 1, -1)
        self.position[ids] = np.clip(moved, 0, self.length - 1)
        self.t[ids] += 1
        reached = self.position[ids] == self.length - 1
        last = reached | (self.t[ids] >= self.limit)
        return dm_env.TimeStep(np.where(last, 2, 1), np.where(reached, 1.0, -0.01),
                               np.where(reached, 0.0, 1.0), self._observation(ids))

    def _observation(self, ids) -> dict[str, np.ndarray]:
        return {"position": np.eye(self.length, dtype=np.float32)[self.position[ids]]}


def _reseed(envs: Corridors, member: int, seed: int) -> None:
    envs.random[member].seed(seed % 2**32)


def _train(tmp_path, seeds, episodes, resume=False, every=3, signal_at=None):
    group = DQNGroup(6, 2, [dataclasses.replace(CONFIG, seed=s, learning_starts=40,
                                                epsilon_decay_steps=300) for s in seeds])
    members = [Member(s, tmp_path / f"seed-{s}") for s in seeds]
    return train_group(Corridors(len(seeds), signal_at), group, members,
                       Schedule(episodes, checkpoint_every=every, resume=resume, progress=False),
                       ViewActor(FlatView()), seed_env=_reseed)


def _rows(path):
    return [{k: v for k, v in row.items() if k not in training_module.WALL_TIME_COLUMNS}
            for row in load_checkpoint(path / "checkpoint.pt")["metrics"]]


def test_a_group_learns_and_each_member_is_its_seed_alone(tmp_path):
    rows = _train(tmp_path / "a", (4, 1), 30)
    late = [np.mean([r["return"] for r in member[-10:]]) for member in rows]
    assert all(value > 0.5 for value in late), late  # the corridor is learned
    _train(tmp_path / "b", (4, 9), 30)
    assert _rows(tmp_path / "a" / "seed-4") == _rows(tmp_path / "b" / "seed-4")
    assert _rows(tmp_path / "a" / "seed-4") != _rows(tmp_path / "a" / "seed-1")
    for seed in (4, 1):
        assert (tmp_path / "a" / f"seed-{seed}" / "metrics.csv").exists()
        assert (tmp_path / "a" / f"seed-{seed}" / "learning_curve.png").exists()


def test_a_resumed_group_continues_as_if_never_stopped(tmp_path):
    _train(tmp_path / "whole", (2, 3), 24)
    _train(tmp_path / "parts", (2, 3), 9)
    _train(tmp_path / "parts", (2, 3), 24, resume=True)
    for seed in (2, 3):
        assert _rows(tmp_path / "whole" / f"seed-{seed}") == \
            _rows(tmp_path / "parts" / f"seed-{seed}")


@pytest.fixture
def sigterm_raises():
    """SIGTERM raises KeyboardInterrupt here (as the CLI's handler raises its Interrupted)."""
    def handler(signum, frame):
        raise KeyboardInterrupt("SIGTERM")

    previous = signal.signal(signal.SIGTERM, handler)
    yield handler
    signal.signal(signal.SIGTERM, previous)


@pytest.mark.parametrize("signal_at", [45, 120])
def test_a_signalled_group_stops_at_its_members_episode_ends_and_resumes_exactly(
        tmp_path, sigterm_raises, signal_at):
    _train(tmp_path / "whole", (2, 3), 24)
    with pytest.raises(TrainingInterrupted) as stopped:
        _train(tmp_path / "cut", (2, 3), 24, signal_at=signal_at)
    assert stopped.value.checkpoint == (tmp_path / "cut").resolve()
    assert signal.getsignal(signal.SIGTERM) is sigterm_raises  # given back
    for seed in (2, 3):
        state = load_checkpoint(tmp_path / "cut" / f"seed-{seed}" / "checkpoint.pt")
        rows = state["metrics"]
        assert 0 < len(rows) < 24 and state["learner"]["counters"]["env_steps"] == sum(
            r["steps"] for r in rows)  # at an episode end: no unfinished episode in it
    done = [len(_rows(tmp_path / "cut" / f"seed-{s}")) for s in (2, 3)]
    assert stopped.value.episodes == min(done)
    _train(tmp_path / "cut", (2, 3), 24, resume=True)
    for seed in (2, 3):
        assert _rows(tmp_path / "cut" / f"seed-{seed}") == \
            _rows(tmp_path / "whole" / f"seed-{seed}")


class _HeldActor(ViewActor):
    """A view actor whose members' actions are held for 3 steps (`ControlHold`)."""

    def __init__(self) -> None:
        super().__init__(FlatView())
        self.hold = ControlHold(3)

    def start_slots(self, members):
        self.hold.start(members)

    def held(self, actions, members):
        return self.hold.apply(actions, members)


def test_the_loop_credits_the_learners_with_the_held_actions(tmp_path):
    seeds = (4, 1)
    group = DQNGroup(6, 2, [dataclasses.replace(CONFIG, seed=s, learning_starts=40,
                                                epsilon_decay_steps=300) for s in seeds])
    credited = {0: [], 1: []}
    observe = group.observe

    def recording(members, obs, actions, *rest):
        for member, action in zip(members, actions, strict=True):
            credited[int(member)].append(int(action))
        observe(members, obs, actions, *rest)

    group.observe = recording
    rows = train_group(Corridors(2), group, [Member(s, tmp_path / str(s)) for s in seeds],
                       Schedule(20, checkpoint_every=0, progress=False), _HeldActor(),
                       seed_env=_reseed)
    for member, member_rows in enumerate(rows):
        actions = iter(credited[member])
        for row in member_rows:
            episode = [next(actions) for _ in range(row["steps"])]
            runs = [len(list(run)) for _, run in itertools.groupby(episode)]
            assert all(length >= 3 for length in runs[:-1]), episode
        assert next(actions, None) is None
