"""The scene specs: one success rule, for single values and for arrays of environments."""

import itertools

import numpy as np
import pytest

from usv_mujoco.suite.scenes import SCENES, Objective


@pytest.mark.parametrize("name", list(SCENES))
def test_the_success_rule_on_scalars_and_arrays_alike(name):
    spec = SCENES[name]
    cases = list(itertools.product((False, True), repeat=3))
    passed, reached, collided = (np.array(column) for column in zip(*cases, strict=True))
    batch = spec.success(passed, reached, collided)
    for k, (p, r, c) in enumerate(cases):
        met = p if spec.objective is Objective.PASS_OBSTACLES else r
        expected = met and not (spec.has_obstacles and c)
        assert bool(spec.success(p, r, c)) is expected == bool(batch[k])
        assert bool(spec.objective_met(p, r)) is met


def test_each_scene_names_its_objective():
    assert SCENES["obstacle_avoidance"].objective is Objective.PASS_OBSTACLES
    assert SCENES["goal_approaching"].objective is Objective.REACH_GOAL
    assert SCENES["path_planning"].objective is Objective.REACH_GOAL
