"""The ensemble's levers: a minimum time in control, the sub-agents' budget; chosen on
validation only."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from agents.ensemble import ControlHold, EnsembleAgent, StackedEnsemble
from agents.networks import StackedQNetworks, build_q_network
from agents.policy import SlotPolicy
from usv_mujoco.experiments.methods import registry, switches
from usv_mujoco.experiments.paper import ablations
from usv_mujoco.experiments.paper.records import Move
from usv_mujoco.experiments.runs.rollout import make_batch, run_episodes

DEFAULT = registry.PROFILES["default"]


def test_a_hold_keeps_a_new_choice_for_its_minimum_steps():
    hold = ControlHold(3)
    hold.start(np.array([0, 1]))
    wanted = [[1, 0], [0, 0], [0, 1], [0, 1], [1, 1]]
    executed = [hold.apply(np.array(w), np.array([0, 1])).tolist() for w in wanted]
    # slot 0: 1 held for 3 steps, then 0 (held 3 more); slot 1: 0 held, then 1 from step 4
    assert executed == [[1, 0], [1, 0], [1, 0], [0, 1], [0, 1]]
    hold.start(np.array([0]))  # a new episode: the next choice is free
    assert hold.apply(np.array([1]), np.array([0])).tolist() == [1]


def test_a_hold_of_one_step_executes_every_choice_and_bad_values_are_named():
    hold = ControlHold(1)
    choices = np.array([0, 1, 1, 0, 1])
    assert [int(hold.apply(choices[i:i + 1], np.array([4]))[0]) for i in range(5)] == [
        0, 1, 1, 0, 1]
    assert hold.apply(choices, None) is choices
    with pytest.raises(ValueError, match="needs the environment .slot. of every row"):
        ControlHold(2).apply(choices, None)
    for bad in (0, 2.0, True):
        with pytest.raises(ValueError, match=rf"min_control_steps must be an integer >= 1, "
                                             rf"got {bad!r}"):
            ControlHold(bad)


class _Flip:
    """A main Q-function whose preferred sub-agent alternates with the sign of obs[0]."""

    n_actions = 2

    def q_values(self, obs):
        obs = np.atleast_2d(obs)
        q = np.stack([obs[:, 0], -obs[:, 0]], axis=1)
        return q[0] if np.ndim(obs) == 1 else q

    def act(self, obs, explore=False):
        return int(np.argmax(self.q_values(obs[None])[0]))


class _Rows:
    def __init__(self, column):
        self.column = column

    def __call__(self, observation):
        return np.asarray(observation, dtype=np.float32)[..., self.column:self.column + 1]

    def batch(self, observations):
        return np.asarray(observations, dtype=np.float32)[:, self.column:self.column + 1]


class _Const:
    def __init__(self, action):
        self.action = action

    def q_values(self, obs):
        q = np.zeros((len(np.atleast_2d(obs)), 5))
        q[:, self.action] = 1.0
        return q


def test_the_ensemble_holds_its_choice_per_slot_and_per_episode():
    ensemble = EnsembleAgent(_Flip(), [_Const(0), _Const(4)], [_Rows(0)] * 2, _Rows(0),
                             min_control_steps=2)
    signs = [1.0, -1.0, -1.0, 1.0, -1.0]
    ensemble.reset()
    single = [ensemble.choose(np.array([s]))[1] for s in signs]
    assert single == [0, 0, 1, 1, 1]
    assert isinstance(ensemble, SlotPolicy)
    ensemble.start_slots(np.array([0, 1]))
    batch = [ensemble.choose_batch(np.array([[s], [-s]]), slots=np.array([0, 1]))[1].tolist()
             for s in signs]
    assert [row[0] for row in batch] == single  # slot 0 plays as the single environment
    assert [row[1] for row in batch] == [1, 1, 0, 0, 0]
    with pytest.raises(ValueError, match="pass slots"):
        ensemble.choose_batch(np.array([[1.0]]))


def _stacked(obs_dim, n_actions, seed, count=1):
    import torch

    torch.manual_seed(seed)
    return StackedQNetworks([build_q_network(obs_dim, n_actions, (8,), False)
                             for _ in range(count)])


@pytest.mark.parametrize("steps", [1, 3])
def test_a_held_ensemble_plays_the_same_episodes_batched_and_alone(steps):
    """run_episodes tells a SlotPolicy its slots and episode starts: each episode is the
    same whichever slot plays it after whichever episode (to the rounding of batch sizes)."""
    from agents.policy import FlatView

    view = FlatView()
    spec = make_batch("path_planning", 1).observation_spec()
    obs_dim = view.batch({k: np.zeros((1, *v.shape)) for k, v in spec.items()}).shape[1]
    subs = [_stacked(obs_dim, 5, seed) for seed in (1, 2)]
    main = _stacked(obs_dim, 2, 3)
    stacked = StackedEnsemble(subs, [view, view], view, False, main, min_control_steps=steps)
    seeds = [11, 12, 13, 14, 15]
    together, alone = (run_episodes(make_batch("path_planning", n, terminate_on_collision=False),
                                    stacked, seeds, owners=[0] * len(seeds)) for n in (3, 1))
    for a, b in zip(together, alone, strict=True):
        assert (a.steps, a.flags.success, a.flags.collided) == (
            b.steps, b.flags.success, b.flags.collided)
        assert a.flags.path_length_m == pytest.approx(b.flags.path_length_m, abs=1e-9)


def test_levers_are_recorded_once_moved_and_bear_on_what_they_change():
    held = DEFAULT.with_switch("min_control_steps", 3)
    assert held.name == "default with min_control_steps=3"
    assert DEFAULT.record() == {"name": "default",
                                "switches": switches.recorded(DEFAULT.switches())}
    assert held.record()["levers"] == {"min_control_steps": 3}
    assert registry.method("ensemble", held).min_control_steps == 3
    assert registry.method("per_ddqn", held) == registry.METHODS["per_ddqn"]
    budget = DEFAULT.with_switch("sub_agent_episodes", 1600)
    assert registry.method("obstacle_avoidance", budget).training.episodes == 1600
    assert registry.method("ensemble", budget).training.episodes == 800
    assert ablations.retrained(DEFAULT, "sub_agent_episodes") == (
        "obstacle_avoidance", "goal_approaching", "ensemble")
    assert ablations.retrained(DEFAULT, "min_control_steps") == ("ensemble",)
    assert list(ablations.lever_profiles(DEFAULT)) == [
        "min_control_steps=3", "min_control_steps=5", "sub_agent_episodes=1600"]
    with pytest.raises(ValueError, match=r"min_control_steps takes \[1, 3, 5\], got 4"):
        DEFAULT.with_switch("min_control_steps", 4)


def test_a_held_ensemble_loads_only_under_its_own_lever(tmp_path):
    from agents.saved_policy import PolicyLoadError
    from usv_mujoco.experiments.methods.loaders import default_policies_dir
    from usv_mujoco.io import copy_tree

    held = DEFAULT.with_switch("min_control_steps", 3)
    with pytest.raises(PolicyLoadError, match=r"\(min_control_steps=1\).*"
                                              r"\(min_control_steps=3\).*--any-profile"):
        registry.load_policy("ensemble", under=held)  # the shipped one records no levers
    assert registry.load_policy("ensemble", under=held, allow_other_profile=True).hold \
        .min_steps == 3
    tmp_path = tmp_path / "policies"
    copy_tree(default_policies_dir(), tmp_path)
    manifest = tmp_path / "ensemble" / "manifest.json"
    record = json.loads(manifest.read_text())
    record["profile"] = held.record()
    manifest.write_text(json.dumps(record))
    assert registry.load_policy("ensemble", tmp_path, under=held).hold.min_steps == 3
    with pytest.raises(PolicyLoadError, match=r"\(min_control_steps=3\)"):
        registry.load_policy("ensemble", tmp_path)


def test_validation_alone_chooses_a_lever_and_a_tie_keeps_the_default():
    def row(value, validation, lever="min_control_steps", is_lever=True):
        return _row({"0": 0.1}, validation, Move(lever, value, is_lever, 1.0))

    base = _row({"0": 0.99}, 0.90)
    rows = {"a": row(3, 0.93), "b": row(5, 0.92),
            "c": row(1600, 0.90, "sub_agent_episodes"),
            "d": row("positions", 0.99, "observations", is_lever=False)}
    assert ablations.chosen_levers(rows, base) == {"min_control_steps": 3,
                                                   "sub_agent_episodes": None}


def test_a_budget_override_keeps_the_levers_ratio_and_lever_values_keep_their_type():
    from usv_mujoco.experiments.runs.training import _budget

    budget = DEFAULT.with_switch("sub_agent_episodes", 1600)
    assert _budget(registry.method("obstacle_avoidance", budget), None) == 1600
    assert _budget(registry.method("obstacle_avoidance", budget), 2) == 4
    assert _budget(registry.method("ensemble", budget), 2) == 2
    assert _budget(registry.method("per_ddqn"), 7) == 7
    for bad in (True, 3.0):
        with pytest.raises(ValueError, match=r"min_control_steps takes \[1, 3, 5\]"):
            DEFAULT.with_switch("min_control_steps", bad)


def test_a_chosen_lever_is_tested_against_the_baselines_over_the_seeds():
    def row(value, by_seed, lever="sub_agent_episodes"):
        return _row(dict(zip(("0", "1"), by_seed, strict=True)), 0.5,
                    Move(lever, value, True, 1.0))

    rows = {"budget": row(1600, [0.9, 0.8]), "hold": row(3, [0.1, 0.1], "min_control_steps")}
    per_seed = {"0": {"per_ddqn": _metrics(0.7)}, "1": {"per_ddqn": _metrics(0.9)}}
    against = ablations.chosen_against(rows, {"sub_agent_episodes": 1600, "min_control_steps": 1},
                                       per_seed, ["per_ddqn"])
    assert list(against) == ["budget"]  # the hold's chosen value is its default: no row
    assert against["budget"]["per_ddqn"].mean_difference == pytest.approx(0.05)
    assert against["budget"]["per_ddqn"].seed_paired_p == 1.0  # 2 seeds: +0.2, -0.1


def _metrics(success):
    """Metrics of one episode whose success rate reads ``success``."""
    from usv_mujoco.experiments.runs.evaluation import summarise
    from usv_mujoco.experiments.runs.records import EpisodeResult

    one = summarise([EpisodeResult(0, True, True, False, 16.0, 10.0, 1.0, 100)])
    return dataclasses.replace(one, success_rate=success)


def _row(success_by_seed, validation, move=None):
    """An ensemble's row over seeds with this success by seed and mean validation success."""
    return ablations.summarise_seeds(
        {s: _metrics(v) for s, v in success_by_seed.items()},
        dict.fromkeys(success_by_seed, validation), move)
