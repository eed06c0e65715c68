"""Policy save/load round trip, manifest contents and mismatch errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from agents.dqn import DQNAgent, DQNConfig
from agents.policy import (
    GreedyQPolicy,
    Policy,
    PolicyLoadError,
    load_policy,
    load_q_function,
    save_policy,
)

CONFIG = DQNConfig(hidden_sizes=(8, 4), dueling=True, seed=7)


def _saved(tmp_path, **manifest):
    agent = DQNAgent(5, 3, CONFIG)
    save_policy(tmp_path / "pol", agent, {"method": "per-ddqn", "seed": 7, **manifest})
    return agent, tmp_path / "pol"


def test_round_trip_gives_same_q_values_and_manifest(tmp_path):
    agent, directory = _saved(tmp_path, observation_keys=["a", "b"], episodes=12)
    policy = load_policy(directory, expected_obs_dim=5, expected_n_actions=3)
    obs = np.random.default_rng(0).normal(size=(10, 5)).astype(np.float32)
    np.testing.assert_array_equal(policy.q_function.q_values(obs), agent.q_values(obs))
    assert policy.act(obs[0]) == agent.act(obs[0])
    assert isinstance(policy, Policy)
    manifest = json.loads((directory / "manifest.json").read_text())
    assert manifest["method"] == "per-ddqn" and manifest["episodes"] == 12
    assert manifest["observation_keys"] == ["a", "b"]
    assert manifest["obs_dim"] == 5 and manifest["n_actions"] == 3
    assert manifest["hyperparameters"] == json.loads(json.dumps(dataclasses.asdict(CONFIG)))
    assert policy.q_function.manifest == manifest


def test_mismatch_errors_name_directory_and_field(tmp_path):
    _, directory = _saved(tmp_path)
    with pytest.raises(PolicyLoadError, match=r"pol.*obs_dim mismatch.*has 5, expected 6"):
        load_q_function(directory, expected_obs_dim=6)
    with pytest.raises(PolicyLoadError, match=r"pol.*n_actions mismatch.*has 3, expected 2"):
        load_policy(directory, expected_n_actions=2)
    with pytest.raises(PolicyLoadError, match=r"nowhere.*no manifest.json"):
        load_policy(tmp_path / "nowhere")


def test_damaged_weights_or_manifest(tmp_path):
    _, directory = _saved(tmp_path)
    weights = directory / "q_network.pt"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(PolicyLoadError, match=r"pol.*q_network.pt cannot be loaded"):
        load_policy(directory)
    (directory / "manifest.json").write_text("{not json")
    with pytest.raises(PolicyLoadError, match="not valid JSON"):
        load_policy(directory)


def test_weights_not_matching_manifest(tmp_path):
    _, directory = _saved(tmp_path)
    manifest = json.loads((directory / "manifest.json").read_text())
    manifest["hidden_sizes"] = [8, 8]
    (directory / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(PolicyLoadError, match="size mismatch"):
        load_policy(directory)


def test_caller_cannot_contradict_the_agent(tmp_path):
    with pytest.raises(ValueError, match="obs_dim"):
        save_policy(tmp_path, DQNAgent(5, 3, CONFIG), {"obs_dim": 4})


def test_greedy_policy_applies_view():
    class Stub:
        def q_values(self, obs):
            return np.array([obs[0], -obs[0]])

    policy = GreedyQPolicy(Stub(), view=lambda o: np.array([o["x"]]))
    assert policy.act({"x": 1.0}) == 0 and policy.act({"x": -1.0}) == 1
    policy.reset()
