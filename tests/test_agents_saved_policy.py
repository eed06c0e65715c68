"""Policy save/load round trip, manifest contents and mismatch errors."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import re
import stat
import threading
import zipfile

import numpy as np
import pytest
import torch

from agents import saved_policy as policy_module
from agents.dqn import DQNAgent, DQNConfig
from agents.policy import GreedyQPolicy, Policy
from agents.saved_policy import DIGEST, PolicyLoadError, load_policy, load_q_function, save_policy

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


def _edit_manifest(directory, **changes):
    manifest = json.loads((directory / "manifest.json").read_text())
    manifest.update(changes)
    for key in [k for k, v in changes.items() if v is MISSING]:
        del manifest[key]
    (directory / "manifest.json").write_text(json.dumps(manifest))


MISSING = object()


def test_manifest_records_the_digest_of_the_weights(tmp_path):
    _, directory = _saved(tmp_path)
    manifest = json.loads((directory / "manifest.json").read_text())
    digest = hashlib.sha256((directory / "q_network.pt").read_bytes()).hexdigest()
    assert manifest[DIGEST] == digest


@pytest.mark.parametrize("where", [0.1, 0.5, 0.9, -1])
def test_a_flipped_byte_in_the_weights_is_refused(tmp_path, where):
    agent, directory = _saved(tmp_path)
    weights = directory / "q_network.pt"
    data = bytearray(weights.read_bytes())
    data[int(where * len(data))] ^= 0x01
    weights.write_bytes(bytes(data))
    with pytest.raises(PolicyLoadError, match=r"pol: q_network.pt is damaged or was replaced"):
        load_policy(directory)


def test_damaged_weights_or_manifest(tmp_path):
    _, directory = _saved(tmp_path)
    weights = directory / "q_network.pt"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(PolicyLoadError, match=r"pol: q_network.pt is damaged"):
        load_policy(directory)
    (directory / "manifest.json").write_text("{not json")
    with pytest.raises(PolicyLoadError, match="not valid JSON"):
        load_policy(directory)


def test_a_pickle_with_code_is_refused_without_suggesting_to_trust_it(tmp_path):
    _, directory = _saved(tmp_path)

    class Payload:
        def __reduce__(self):
            return (os.system, ("echo owned",))

    buffer = io.BytesIO()
    torch.save({"w": Payload()}, buffer)
    (directory / "q_network.pt").write_bytes(buffer.getvalue())
    _edit_manifest(directory, **{DIGEST: hashlib.sha256(buffer.getvalue()).hexdigest()})
    refusal = r"holds a pickled \w+\.system.*arbitrary code"
    with pytest.raises(PolicyLoadError, match=refusal) as info:
        load_policy(directory)
    assert "weights_only" not in str(info.value) and "\n" not in str(info.value)


def test_weights_not_matching_manifest(tmp_path):
    _, directory = _saved(tmp_path)
    _edit_manifest(directory, hidden_sizes=[8, 8])
    with pytest.raises(PolicyLoadError, match="does not fit the manifest's network.*size mismatch"):
        load_policy(directory)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"obs_dim": MISSING}, "obs_dim is missing"),
        ({"hidden_sizes": MISSING}, "hidden_sizes is missing"),
        ({"dueling": MISSING}, "dueling is missing"),
        ({DIGEST: MISSING}, f"{DIGEST} is missing"),
        ({"obs_dim": "5"}, "obs_dim must be an integer >= 1, got '5'"),
        ({"n_actions": -3}, "n_actions must be an integer >= 1, got -3"),
        ({"n_actions": True}, "n_actions must be an integer >= 1, got True"),
        ({"hidden_sizes": "8,4"}, "hidden_sizes must be a list of integers >= 1"),
        ({"hidden_sizes": [8, 0]}, "hidden_sizes must be a list of integers >= 1"),
        ({"hidden_sizes": []}, "a dueling network needs hidden_sizes"),
        ({"dueling": "no"}, "dueling must be true or false, got 'no'"),
        ({DIGEST: "abc"}, f"{DIGEST} must be 64 hexadecimal digits"),
        ({"hidden_sizes": [100_000, 100_000, 4]}, "more than q_network.pt"),
        ({"obs_dim": 10**12}, "more than q_network.pt"),
    ],
)
def test_bad_manifest_fields_are_refused_before_anything_is_built(tmp_path, changes, message,
                                                                   monkeypatch):
    _, directory = _saved(tmp_path)
    _edit_manifest(directory, **changes)

    def no_network(*args):
        raise AssertionError("a network was built from a bad manifest")

    monkeypatch.setattr(policy_module, "build_q_network", no_network)
    with pytest.raises(PolicyLoadError, match=re.escape(message)) as info:
        load_policy(directory)
    assert str(directory) in str(info.value)


def test_a_policies_path_that_is_a_file_is_a_policy_load_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(PolicyLoadError, match="cannot read manifest.json"):
        load_policy(tmp_path / "file" / "per_ddqn")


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


def _unblock_after(fifo, seconds: float = 5.0) -> threading.Timer:
    """Open ``fifo`` for writing after a while, so a reader that blocks on it returns (the test
    then fails on the message instead of hanging)."""
    timer = threading.Timer(seconds, lambda: os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)))
    timer.start()
    return timer


@pytest.mark.parametrize("name", ["manifest.json", "q_network.pt"])
def test_a_named_pipe_is_refused_without_opening_it(tmp_path, name):
    _, directory = _saved(tmp_path)
    (directory / name).unlink()
    os.mkfifo(directory / name)
    timer = _unblock_after(directory / name)
    try:
        with pytest.raises(PolicyLoadError, match=rf"pol/{name}: it is a named pipe"):
            load_policy(directory)
    finally:
        timer.cancel()


@pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")
def test_a_device_or_a_link_to_one_is_refused(tmp_path):
    _, directory = _saved(tmp_path)
    weights = directory / "q_network.pt"
    weights.unlink()
    os.mknod(weights, 0o600 | stat.S_IFCHR, os.makedev(1, 3))  # a null device: reads nothing
    with pytest.raises(PolicyLoadError, match="q_network.pt: it is a character device"):
        load_policy(directory)
    weights.unlink()
    os.mknod(tmp_path / "null", 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    weights.symlink_to(tmp_path / "null")
    with pytest.raises(PolicyLoadError, match="q_network.pt: it is a symbolic link"):
        load_policy(directory)


def test_a_link_to_a_regular_file_is_refused(tmp_path):
    _, directory = _saved(tmp_path)
    weights = directory / "q_network.pt"
    weights.rename(tmp_path / "elsewhere.pt")
    weights.symlink_to(tmp_path / "elsewhere.pt")
    with pytest.raises(PolicyLoadError, match="q_network.pt: it is a symbolic link"):
        load_policy(directory)


def test_files_too_large_are_refused_before_they_are_read(tmp_path, monkeypatch):
    _, directory = _saved(tmp_path)
    monkeypatch.setattr(policy_module, "MAX_WEIGHTS_BYTES", 2**20)
    with open(directory / "q_network.pt", "r+b") as weights:
        weights.truncate(2**20 + 1)  # sparse: large, yet nothing written
    with pytest.raises(PolicyLoadError, match=r"q_network.pt is 1048577 bytes, more than the "
                                              r"1048576 accepted"):
        load_policy(directory)
    monkeypatch.setattr(policy_module, "MAX_MANIFEST_BYTES", 100)
    with pytest.raises(PolicyLoadError, match=r"manifest.json is \d+ bytes, more than the 100"):
        load_policy(directory)


def test_a_compressed_weights_bomb_is_refused_unread(tmp_path, monkeypatch):
    agent, directory = _saved(tmp_path)
    buffer = io.BytesIO()
    torch.save({**agent.online.state_dict(), "pad": torch.zeros(2**20)}, buffer)  # 4 MiB
    bomb = io.BytesIO()
    with zipfile.ZipFile(buffer) as plain, zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        for member in plain.infolist():
            z.writestr(member.filename, plain.read(member))
    assert len(bomb.getvalue()) < 2**20  # small on disk, 4 MiB once expanded
    (directory / "q_network.pt").write_bytes(bomb.getvalue())
    _edit_manifest(directory, **{DIGEST: hashlib.sha256(bomb.getvalue()).hexdigest()})
    monkeypatch.setattr(policy_module, "MAX_WEIGHTS_BYTES", 2**20)
    monkeypatch.setattr(torch, "load", lambda *a, **k: pytest.fail("the bomb was loaded"))
    with pytest.raises(PolicyLoadError, match=r"q_network.pt expands to \d+ bytes, more than "
                                              r"the 1048576 accepted"):
        load_policy(directory)


def test_a_manifest_nested_too_deep_is_one_clear_error(tmp_path):
    _, directory = _saved(tmp_path)
    (directory / "manifest.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(PolicyLoadError, match="manifest.json is not valid JSON .it nests too"):
        load_policy(directory)
