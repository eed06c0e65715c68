"""Observation views: what the learners see of a scene."""

import numpy as np
import pytest

from usv_mujoco import suite
from usv_mujoco.suite.scenes import SCENE_OBSERVATIONS
from usv_mujoco.suite.views import ObservationView, scene_view


def test_view_scales_positions_and_makes_obstacles_relative():
    env = suite.load("usv", "path_planning", task_kwargs={"random": 0})
    obs = env.reset().observation
    view = scene_view("path_planning")
    flat = view(obs)
    assert flat.dtype == np.float32 and flat.shape == (view.size(env.observation_spec()),)
    own = obs["usv_positions"][-1]
    n_own = obs["usv_positions"].size
    np.testing.assert_allclose(flat[:n_own], obs["usv_positions"].ravel() / 10.0, rtol=1e-6)
    start = n_own + 2 + 3
    rel = (obs["obstacle_positions"] - own).ravel() / 10.0
    np.testing.assert_allclose(flat[start : start + rel.size], rel, rtol=1e-5, atol=1e-6)


def test_sub_scene_keys_have_the_same_layout_in_the_main_scene():
    """A sub-agent trained in its scene reads the main scene's entries of the same layout."""
    main_spec = suite.load("usv", "path_planning").observation_spec()
    for sub in ("obstacle_avoidance", "goal_approaching"):
        sub_spec = suite.load("usv", sub).observation_spec()
        assert scene_view(sub).keys == SCENE_OBSERVATIONS[sub] == tuple(sub_spec)
        for key in sub_spec:
            assert sub_spec[key].shape == main_spec[key].shape, key
            np.testing.assert_array_equal(sub_spec[key].minimum, main_spec[key].minimum)
            np.testing.assert_array_equal(sub_spec[key].maximum, main_spec[key].maximum)


def test_view_of_given_keys():
    assert ObservationView(["heading"]).keys == ("heading",)
    with pytest.raises(ValueError, match=r"unknown scene 'swimming'; valid scenes"):
        scene_view("swimming")


def test_a_batch_of_views_is_the_views_of_its_rows_bit_for_bit():
    batch = suite.load_batch("usv", "path_planning", 4, seeds=[3, 4, 5, 6])
    observations = batch.step(np.array([2, 1, 3, 2])).observation
    for name in ("path_planning", "obstacle_avoidance", "goal_approaching"):
        view = scene_view(name)
        rows = view.batch(observations)
        for i in range(4):
            single = view({key: value[i] for key, value in observations.items()})
            np.testing.assert_array_equal(rows[i], single)
