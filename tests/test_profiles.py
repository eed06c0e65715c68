"""The profiles: each switch changes what it says, and policies keep to their own profile."""

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from usv_mujoco import suite
from usv_mujoco.experiments.methods import loaders, readings, registry
from usv_mujoco.experiments.runs.records import Scenes
from usv_mujoco.suite import constants
from usv_mujoco.suite.scenes import READINGS, SCENES, Readings, scene_spec
from usv_mujoco.suite.views import scene_view

PROFILES_PAGE = Path(__file__).resolve().parents[1] / "docs" / "concepts" / "profiles.md"
PAPER = registry.PROFILES["paper"]
DEFAULT = registry.PROFILES["default"]


def load(task, profile, seed=0, **kwargs):
    return suite.load("usv", task, task_kwargs={"random": seed, "profile": profile, **kwargs})


def _hold_obstacles(env, positions):
    """Obstacles held at ``positions`` (n, 2) for the episode."""
    traffic = env.task.traffic
    traffic.positions[0] = traffic.ends[0] = positions
    env.physics.place_obstacles([0], positions[None])


def _place(env, x, y):
    env.physics.place_vessels([0], np.array([x]), np.array([y]), np.array([math.pi / 2]))


def test_the_default_profile_is_what_the_suite_gives_without_one():
    assert scene_spec("path_planning", "default") is SCENES["path_planning"]
    assert scene_spec("path_planning") is SCENES["path_planning"]
    assert registry.method("ensemble", "default") == registry.METHODS["ensemble"]
    assert all(DEFAULT.apply(m) == m for m in registry.METHODS.values())


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_main_reward_pays_the_bonus_where_the_profile_says(profile):
    env = load("path_planning", profile)
    env.reset()
    _hold_obstacles(env, np.array([[-8.0, -5.0], [8.0, -5.0], [-5.0, -5.0]]))
    _place(env, 3.0, -5.3)
    while not env.task.flags.obstacles_passed:  # north, until above every obstacle
        ts = env.step(2)
    assert not ts.last()
    paid_on_passing = env.task.reward_terms == {"success": 1.5}
    assert paid_on_passing == (profile == "paper")
    goal = env.physics.goal_position()
    _place(env, goal[0], goal[1] - 1.5)
    for _ in range(30):
        ts = env.step(2)
        if ts.last():
            break
    assert ts.last() and env.task.flags.success
    assert (ts.reward == 1.5) == (profile == "default")
    if profile == "paper":  # the goal ends the episode with the progress term of eq. (8)
        assert set(env.task.reward_terms) == {"progress"}


def test_the_passing_bonus_is_paid_once():
    env = load("path_planning", "paper")
    env.reset()
    _hold_obstacles(env, np.array([[-8.0, -5.0], [8.0, -5.0], [-5.0, -5.0]]))
    _place(env, 3.0, -5.3)
    rewards = [env.step(2).reward for _ in range(20)]
    assert env.task.flags.obstacles_passed and rewards.count(1.5) == 1


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_avoidance_start_follows_the_profile(profile):
    batch = suite.load_batch("usv", "obstacle_avoidance", 64, seeds=0,
                             task_kwargs={"profile": profile})
    start_y = batch.reset().observation["usv_positions"][:, -1, 1]
    if profile == "default":
        assert np.all(start_y == constants.USV_START_Y_M)
    else:
        low, high = constants.AVOIDANCE_START_Y_REGION_M
        assert np.all((low <= start_y) & (start_y <= high)) and np.ptp(start_y) > 2.0
    main = suite.load_batch("usv", "path_planning", 8, seeds=0,
                            task_kwargs={"profile": profile})
    assert np.all(main.reset().observation["usv_positions"][:, -1, 1] == constants.USV_START_Y_M)


def test_paper_observations_are_positions_in_the_world_frame():
    assert scene_spec("obstacle_avoidance", "paper").observations == (
        "usv_positions", "obstacle_positions")
    assert scene_spec("goal_approaching", "paper").observations == (
        "usv_positions", "goal_position")
    env = load("path_planning", "paper", seed=3)
    observation = env.reset().observation
    assert tuple(observation) == ("usv_positions", "obstacle_positions", "goal_position")
    np.testing.assert_allclose(observation["goal_position"], env.physics.goal_position())
    paper, ours = scene_view("path_planning", "paper"), scene_view("path_planning")
    flat = paper(observation)
    assert flat.shape == (6 + 18 + 2,)
    world = observation["obstacle_positions"].ravel() / constants.ARENA_HALF_SIZE_M
    np.testing.assert_allclose(flat[6:24], world, rtol=1e-6)  # not relative to the vessel
    kinematic = load("path_planning", "default", seed=3).reset().observation
    own = kinematic["usv_positions"][-1]
    relative = (kinematic["obstacle_positions"] - own).ravel() / constants.ARENA_HALF_SIZE_M
    np.testing.assert_allclose(ours(kinematic)[11:29], relative, rtol=1e-6)


def test_method_switches_change_their_methods_only():
    assert registry.method("dueling_dqn", "paper").training.config.double is False
    assert registry.method("dueling_dqn").training.config.double is True
    assert registry.method("per_ddqn", "paper").training.config.double is True
    assert registry.method("ensemble", "paper").sees_proposals is False
    assert registry.method("ensemble").sees_proposals is True
    assert PAPER.bearing_on("dueling_dqn") == ("main_reward", "observations", "dueling_double",
                                               "baseline_schedules", "loss")
    assert PAPER.bearing_on("per_ddqn") == ("main_reward", "observations", "baseline_schedules",
                                            "loss")
    assert PAPER.bearing_on("obstacle_avoidance") == ("avoidance_start", "observations", "loss",
                                                      "sub_agent_episodes")
    assert PAPER.bearing_on("goal_approaching") == ("observations", "loss", "sub_agent_episodes")
    assert PAPER.bearing_on("ensemble") == ("main_reward", "observations", "sees_proposals",
                                            "loss", "min_control_steps")
    assert PAPER.bearing_on("linear_voting") == ()


def test_the_printed_settings_no_profile_follows_are_switches_recorded_once_moved():
    main = registry.method("ensemble").training.config
    for name in registry.BASELINES:
        own = registry.method(name, PAPER).training.config
        moved = registry.method(name, PAPER.with_switch("baseline_schedules", "main"))
        config = moved.training.config
        assert (own.epsilon_decay_steps, own.beta_anneal_steps) == (20_000, 200_000)
        assert (config.epsilon_decay_steps, config.beta_anneal_steps) == (
            main.epsilon_decay_steps, main.beta_anneal_steps)
        assert config == dataclasses.replace(own, epsilon_decay_steps=10_000,
                                             beta_anneal_steps=75_000)
    assert registry.method("ensemble", PAPER.with_switch("baseline_schedules", "main")) == (
        registry.method("ensemble", PAPER))
    squared = PAPER.with_switch("loss", "squared")
    assert {registry.method(m, squared).training.config.loss for m in registry.TRAINABLE} == {
        "squared"}
    assert {registry.method(m, PAPER).training.config.loss for m in registry.TRAINABLE} == {
        "huber"}
    # Both named profiles record exactly what they recorded before these switches existed.
    for profile in registry.PROFILES.values():
        assert set(profile.record()["switches"]) == {
            "main_reward", "avoidance_start", "observations", "dueling_double", "sees_proposals"}
    assert squared.record()["switches"]["loss"] == "squared"


def test_a_variant_changes_one_switch_and_says_so():
    variant = PAPER.with_switch("main_reward", "goal")
    assert variant.name == "paper with main_reward=goal"
    assert {k for k, v in variant.switches().items() if v != PAPER.switches()[k]} == {
        "main_reward"}
    with pytest.raises(ValueError, match=r"unknown switch 'speed'.*valid switches"):
        PAPER.with_switch("speed", 1)
    with pytest.raises(ValueError, match=r"main_reward takes \['goal', 'obstacles_passed'\]"):
        PAPER.with_switch("main_reward", "north")


def test_bad_profiles_and_readings_name_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown profile 'papr'; valid profiles: "
                                         r"\['default', 'paper'\]"):
        registry.profile("papr")
    with pytest.raises(ValueError, match=r"unknown profile 'papr'"):
        load("path_planning", "papr")
    with pytest.raises(ValueError, match=r"unknown observations reading 'pixels'; valid: "
                                         r"\['kinematic', 'positions'\]"):
        Readings(observations="pixels")
    assert READINGS["paper"] == PAPER.scenes


def test_policies_are_refused_under_a_profile_they_were_not_trained_under():
    from agents.saved_policy import PolicyLoadError

    other = DEFAULT.with_switch("main_reward", "obstacles_passed")
    with pytest.raises(PolicyLoadError, match=r"trained under profile 'default' "
                                              r"\(main_reward='goal'\).*--any-profile"):
        registry.load_policy("per_ddqn", under=other)
    assert registry.load_policy("per_ddqn", under=other, allow_other_profile=True) is not None
    # the switch does not bear on the sub-agents: the voting rules load them as they are
    assert registry.load_policy("linear_voting", under=other) is not None
    with pytest.raises(PolicyLoadError, match="trained under profile 'default'"):
        registry.load_policy("ensemble", loaders.default_policies_dir(), under="paper")


def test_the_gymnasium_ids_take_a_profile():
    gymnasium = pytest.importorskip("gymnasium")
    import usv_mujoco.gym  # noqa: F401  (registers the ids)

    default = gymnasium.make("USV/PathPlanning-v0")
    paper = gymnasium.make("USV/PathPlanning-v0", profile="paper")
    assert default.observation_space.shape == (31,) and paper.observation_space.shape == (26,)
    default.close()
    paper.close()


def test_the_manuals_table_of_profiles_is_the_registrys():
    text = PROFILES_PAGE.read_text()
    assert readings.profile_table() in text
    for switch in registry.SWITCH_VALUES:
        assert re.search(rf"^\| `{switch}` \|", text, re.M)


def test_paired_tests_pair_by_seed_and_by_scene():
    from usv_mujoco.experiments.runs.seeds import outcome_text, paired_tests
    from usv_mujoco.experiments.statistics import crossed_difference, scene_clustered

    ours, theirs = (1, 1, 1, 1), (1, 0, 0, 1)
    seeds = [str(s) for s in range(6)]
    success = {s: {"ensemble": 1.0, "per_ddqn": 0.5} for s in seeds}
    outcomes = {s: {"ensemble": outcome_text(ours), "per_ddqn": outcome_text(theirs)}
                for s in seeds}
    test = paired_tests(success, outcomes, "ensemble", ["ensemble", "per_ddqn"])["per_ddqn"]
    assert test.mean_difference == pytest.approx(0.5)
    assert test.seed_paired_p == pytest.approx(2 / 64)  # all six seeds agree in sign
    assert (test.scene_paired.reference_only, test.scene_paired.method_only) == (12, 0)
    assert test.scene_paired.clustered == scene_clustered([ours] * 6, [theirs] * 6)
    assert test.scene_paired.crossed == crossed_difference([ours] * 6, [theirs] * 6)
    assert test.scene_paired.clustered.mean_difference == pytest.approx(0.5)
    assert test.to_json()["scene_paired"]["ensemble_only"] == 12
    assert paired_tests(success, {}, "ensemble", ["per_ddqn"])["per_ddqn"].scene_paired is None


def test_a_report_directory_keeps_its_profile(tmp_path):
    from usv_mujoco.experiments.paper.reproduce import ReproduceConfig, _check_out_profile

    _check_out_profile(ReproduceConfig(out=tmp_path, profile="paper"))
    _check_out_profile(ReproduceConfig(out=tmp_path, profile="paper"))
    with pytest.raises(ValueError, match=r"under profile 'paper', not 'default': give another"):
        _check_out_profile(ReproduceConfig(out=tmp_path))


def test_compare_needs_another_profiles_training_run(tmp_path):
    from usv_mujoco.experiments.paper.reproduce import ReproduceConfig, compared_record
    from usv_mujoco.io import write_json

    config = ReproduceConfig(out=tmp_path / "r", compare=tmp_path / "other")
    with pytest.raises(ValueError, match="no seeds.json there"):
        compared_record(config)
    record = _seeds_record(PAPER.summary(), Scenes(1000, 0), 0.9, 16.0)
    (tmp_path / "other").mkdir()
    write_json(tmp_path / "other" / "seeds.json", record.to_json())
    assert compared_record(config) == record
    with pytest.raises(ValueError, match="same profile 'paper'"):
        compared_record(ReproduceConfig(out=tmp_path / "r", compare=tmp_path / "other",
                                        profile="paper"))
    with pytest.raises(ValueError, match="not on this run's scenes"):
        compared_record(ReproduceConfig(out=tmp_path / "r", compare=tmp_path / "other",
                                        episodes=200))


def test_the_exact_mcnemar_test_takes_thousands_of_discordant_pairs():
    from usv_mujoco.experiments.statistics import mcnemar_exact

    b, c, p = mcnemar_exact([1] * 3000 + [0] * 2000, [0] * 3000 + [1] * 2000)
    assert (b, c) == (3000, 2000) and 0.0 < p < 1e-40
    assert mcnemar_exact([1] * 600 + [0] * 600, [0] * 600 + [1] * 600)[2] == pytest.approx(1.0)


def test_the_default_profiles_target_is_checked_on_all_three_counts():
    from usv_mujoco.experiments.paper.seeds_report import _target

    def record(success, path):
        return _seeds_record(DEFAULT.summary(), Scenes(2, 0), success, path)

    assert _target(record(0.975, 16.4), [])[-1].endswith("reached.")
    missed = _target(record(0.878, 16.92), ["dueling_dqn"])[-1]
    assert missed.endswith("not reached (success 87.8%; path 16.92 m; significantly below "
                           "dueling_dqn).")
    assert "not reached (significantly below per_ddqn)" in _target(record(0.98, 16.0),
                                                                   ["per_ddqn"])[-1]


def _metrics(**values):
    """Metrics of one successful episode, with ``values`` in place of its own."""
    from usv_mujoco.experiments.runs.evaluation import summarise
    from usv_mujoco.experiments.runs.records import EpisodeResult

    one = summarise([EpisodeResult(0, True, True, False, 16.0, 10.0, 1.0, 100)])
    return dataclasses.replace(one, **values)


def _seeds_record(profile, scenes, success, path):
    """A two-seed training record whose ensemble has mean success ``success`` over the seeds
    and successful path ``path`` (m) in each."""
    from usv_mujoco.experiments.paper.records import SeedsRecord
    from usv_mujoco.experiments.statistics import seed_summary

    return SeedsRecord(
        profile=profile, training_seeds=(0, 1), evaluation=scenes,
        across_seeds={"ensemble": seed_summary({"0": success, "1": success})},
        per_seed={s: {"ensemble": _metrics(success_rate=success, path_length_successful_m=path)}
                  for s in ("0", "1")},
        ensemble_against={}, selection={}, training={})


def test_each_named_profile_ships_its_own_policies_the_records_selection():
    root = loaders.default_policies_dir()
    assert loaders.default_policies_dir("paper") == root / "paper"
    assert loaders.default_policies_dir("paper with loss=squared") == root / "paper"
    with pytest.raises(ValueError, match=r"no policies are shipped for profile 'papr'; "
                                         r"shipped: \['default', 'paper'\]"):
        loaders.default_policies_dir("papr")
    for name, record in (("default", "seeds.json"), ("paper", "seeds_paper.json")):
        shipped = json.loads((loaders.default_policies_dir(name) / "selection.json").read_text())
        assert shipped == json.loads((root / record).read_text())["selection"]
        for method in registry.TRAINABLE:
            manifest = loaders.default_policies_dir(name) / method / "manifest.json"
            data = json.loads(manifest.read_text())
            assert data["profile"]["name"] == name
            assert data["seed"] == shipped[method]["seed"]
    # a shipped paper ensemble carries the sub-agents of its own seed, pinned by digest
    ensemble = loaders.default_policies_dir("paper") / "ensemble"
    pins = json.loads((ensemble / "manifest.json").read_text())["sub_agent_sha256"]
    for name, digest in pins.items():
        sub = json.loads((ensemble / loaders.SUB_AGENTS_DIR / name / "manifest.json").read_text())
        assert sub["weights_sha256"] == digest and sub["seed"] == shipped["ensemble"]["seed"]
