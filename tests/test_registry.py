"""The method registry: the one list of methods, their budgets, configs and paper figures."""

import hashlib
import json
import shutil

import pytest

from agents.saved_policy import PolicyLoadError
from usv_mujoco import cli
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import SUB_AGENTS_DIR, default_policies_dir
from usv_mujoco.experiments.methods.registry import METHODS, load_policy, paper_table
from usv_mujoco.vessel.params import VesselParams


def test_training_budgets_follow_the_paper():
    budgets = {name: METHODS[name].training.episodes for name in registry.TRAINABLE}
    assert budgets == {"obstacle_avoidance": 800, "goal_approaching": 800, "ensemble": 800,
                       "per_ddqn": 2400, "dueling_dqn": 2400}


def test_table_2_settings_per_scene():
    config = {name: METHODS[name].training.config for name in registry.TRAINABLE}
    assert (config["obstacle_avoidance"].learning_rate,
            config["obstacle_avoidance"].hidden_sizes) == (5e-4, (64, 64, 32))
    assert (config["goal_approaching"].learning_rate,
            config["goal_approaching"].hidden_sizes) == (1e-3, (32, 32, 16))
    assert (config["ensemble"].learning_rate, config["ensemble"].hidden_sizes) == (
        5e-4, (32, 32, 16))
    assert {c.batch_size for c in config.values()} == {256}
    assert {c.gamma for c in config.values()} == {0.99}
    assert config["dueling_dqn"].dueling and not config["dueling_dqn"].prioritized


def test_paper_tables_in_the_papers_row_order():
    assert paper_table(3) == ("rank_voting", "linear_voting", "ensemble")
    assert paper_table(4) == ("astar_orca", "dueling_dqn", "per_ddqn", "ensemble")
    assert METHODS["ensemble"].paper.success_rate == 0.93
    with pytest.raises(ValueError, match="valid tables"):
        paper_table(5)


def test_training_order_puts_what_a_method_uses_first():
    order = list(registry.TRAINABLE)
    for name in order:
        for used in METHODS[name].uses:
            assert order.index(used) < order.index(name)
    assert registry.trained_policies(["linear_voting"]) == ("obstacle_avoidance",
                                                            "goal_approaching")
    assert registry.trained_policies(["dueling_dqn", "ensemble"]) == (
        "obstacle_avoidance", "goal_approaching", "ensemble", "dueling_dqn")


def test_unknown_and_repeated_methods_are_refused():
    with pytest.raises(ValueError, match="unknown method 'a_star'; valid methods"):
        load_policy("a_star")
    with pytest.raises(ValueError, match="repeated.*random"):
        registry.check_methods(["random", "random"])
    with pytest.raises(ValueError, match="valid methods"):
        registry.check_methods([])


def test_cli_choices_come_from_the_registry():
    parser = cli.build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    train_method = next(a for a in commands["train"]._actions if a.dest == "method")
    assert set(train_method.choices) == set(registry.TRAINABLE)
    replay_method = next(a for a in commands["replay"]._actions if a.dest == "method")
    assert list(replay_method.choices) == list(METHODS)
    evaluate_methods = next(a for a in commands["evaluate"]._actions if a.dest == "methods")
    assert evaluate_methods.default == list(registry.PAPER_METHODS)


def test_every_shipped_method_loads_and_acts():
    from usv_mujoco.experiments.runs.rollout import make_env

    for name, entry in METHODS.items():
        if entry.scene is None:
            continue
        policy = load_policy(name)
        env = make_env(entry.training.task if entry.training else "path_planning", 0,
                       entry.action_mode)
        action = policy.act(env.reset().observation)
        env.step(action)


# -- policies are verified on load ------------------------------------------------------------
@pytest.fixture
def policies(tmp_path):
    """A copy of the shipped policies to damage."""
    copy = tmp_path / "policies"
    shutil.copytree(default_policies_dir(), copy)
    return copy


def test_shipped_policies_record_their_digests_and_the_ensemble_pins_its_sub_agents():
    root = default_policies_dir()
    digests = {}
    for name in registry.TRAINABLE:
        manifest = json.loads((root / name / "manifest.json").read_text())
        digests[name] = hashlib.sha256((root / name / "q_network.pt").read_bytes()).hexdigest()
        assert manifest["weights_sha256"] == digests[name]
    ensemble = json.loads((root / "ensemble" / "manifest.json").read_text())
    own = root / "ensemble" / SUB_AGENTS_DIR  # the sub-agents of the ensemble's training seed
    for name in registry.SUB_AGENTS:
        directory = own / name if own.is_dir() else root / name
        digest = hashlib.sha256((directory / "q_network.pt").read_bytes()).hexdigest()
        assert ensemble["sub_agent_sha256"][name] == digest
        assert json.loads((directory / "manifest.json").read_text())["weights_sha256"] == digest


def test_a_flipped_byte_fails_the_evaluation_in_one_line(policies, capsys):
    weights = policies / "dueling_dqn" / "q_network.pt"
    data = bytearray(weights.read_bytes())
    data[len(data) // 2] ^= 0x01  # inside the weights: torch alone would load it
    weights.write_bytes(bytes(data))
    assert cli.main(["evaluate", "--methods", "dueling_dqn", "--episodes", "1", "--workers", "1",
                     "--quiet", "--policies", str(policies)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"policy {policies / 'dueling_dqn'}: q_network.pt is damaged or was replaced" in err


@pytest.mark.parametrize(("field", "value", "message"), [
    ("obs_dim", None, "obs_dim is missing"),
    ("hidden_sizes", None, "hidden_sizes is missing"),
    ("hidden_sizes", ["32", 32, 16], "hidden_sizes must be a list of integers >= 1"),
    ("obs_dim", 10**9, "more than q_network.pt"),
])
def test_a_bad_manifest_fails_the_evaluation_in_one_line(policies, capsys, field, value, message):
    path = policies / "per_ddqn" / "manifest.json"
    manifest = json.loads(path.read_text())
    if value is None:
        del manifest[field]
    else:
        manifest[field] = value
    path.write_text(json.dumps(manifest))
    assert cli.main(["evaluate", "--methods", "per_ddqn", "--episodes", "1", "--workers", "1",
                     "--quiet", "--policies", str(policies)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_the_ensemble_refuses_sub_agents_it_was_not_trained_with(policies):
    from agents.saved_policy import load_q_function, write_policy

    own = policies / "ensemble" / SUB_AGENTS_DIR  # the sub-agents the ensemble loads
    for directory in {policies / "goal_approaching", (own if own.is_dir() else policies)
                      / "goal_approaching"}:
        saved = load_q_function(directory)
        weights = {k: v + 1e-3 for k, v in saved.network.state_dict().items()}
        write_policy(directory, weights, saved.manifest)  # another, self-consistent sub-agent
    assert load_policy("goal_approaching", policies) is not None
    assert load_policy("linear_voting", policies) is not None  # voting pins nothing
    with pytest.raises(PolicyLoadError, match=r"ensemble: was trained with a sub-agent "
                                              r"goal_approaching whose weights have SHA-256"):
        load_policy("ensemble", policies)


def test_shipped_manifests_name_seed_budget_validation_and_vessel():
    for name in registry.TRAINABLE:
        manifest = json.loads((default_policies_dir() / name / "manifest.json").read_text())
        assert isinstance(manifest["seed"], int)
        assert manifest["episodes"] == METHODS[name].training.episodes
        assert 0.0 <= manifest["validation_success"] <= 1.0
        assert manifest["vessel"] == VesselParams.preset("paper").identity()


def test_a_policy_trained_on_another_vessel_is_refused(policies):
    path = policies / "per_ddqn" / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["vessel"] = VesselParams.preset("otter").identity()
    path.write_text(json.dumps(manifest))
    with pytest.raises(PolicyLoadError, match=r"per_ddqn: was trained on the vessel preset "
                                              r"'otter'.*not on the vessel it is asked to "
                                              r"drive, preset 'paper'"):
        load_policy("per_ddqn", policies)
    otter = VesselParams.preset("otter")
    assert load_policy("per_ddqn", policies, vessel=otter) is not None
    heavy = VesselParams.preset("paper").replace(mass=20.0)
    with pytest.raises(PolicyLoadError, match=r"\(no preset\)"):
        load_policy("dueling_dqn", policies, vessel=heavy)
    assert load_policy("dueling_dqn", policies, vessel=heavy,
                       policy_vessel=VesselParams.preset("paper")) is not None


def test_a_policy_without_a_vessel_record_is_refused(policies):
    path = policies / "dueling_dqn" / "manifest.json"
    manifest = json.loads(path.read_text())
    del manifest["vessel"]
    path.write_text(json.dumps(manifest))
    with pytest.raises(PolicyLoadError, match="does not say which vessel"):
        load_policy("dueling_dqn", policies)
