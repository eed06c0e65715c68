"""The method registry: the one list of methods, their budgets, configs and paper figures."""

import pytest

from usv_mujoco import cli
from usv_mujoco.experiments import registry
from usv_mujoco.experiments.registry import METHODS, load_policy, paper_table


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
    from usv_mujoco.experiments.rollout import make_env

    for name, entry in METHODS.items():
        if entry.scene is None:
            continue
        policy = load_policy(name)
        env = make_env(entry.training.task if entry.training else "path_planning", 0,
                       entry.action_mode)
        action = policy.act(env.reset().observation)
        env.step(action)
