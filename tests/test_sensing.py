"""Noisy obstacle sensing and the Kalman tracker."""

import numpy as np
import pytest

from usv_mujoco.suite import scene
from usv_mujoco.world.sensing import ObstacleSensor


def test_kalman_tracker_beats_raw_measurements_by_30_percent():
    from usv_mujoco import suite

    errors = {"none": [], "kalman": []}
    for tracker in errors:
        env = suite.load(
            "usv", "path_planning",
            task_kwargs={"random": 0, "sensor_noise_std": 0.2, "tracker": tracker,
                         "terminate_on_collision": False},
        )
        for _ in range(5):
            ts = env.reset()
            for _ in range(100):
                ts = env.step(2)
                seen = ts.observation["obstacle_positions"][:, -1]
                errors[tracker].append(seen - env.physics.obstacle_positions())
    rmse = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errors.items()}
    assert rmse["none"] == pytest.approx(0.2, rel=0.1)
    assert rmse["kalman"] <= 0.7 * rmse["none"], rmse


def test_noise_free_sensor_is_exact():
    sensor = ObstacleSensor(0.0, "none", scene.CONTROL_TIMESTEP_S)
    truth = np.array([[1.0, 2.0], [3.0, 4.0]])
    rng = np.random.RandomState(0)
    np.testing.assert_array_equal(sensor.reset(truth, rng), truth)
    np.testing.assert_array_equal(sensor.observe(truth, rng), truth)


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="valid trackers"):
        ObstacleSensor(0.1, "ukf", 0.2)
    with pytest.raises(ValueError, match="sensor_noise_std"):
        ObstacleSensor(-0.1, "none", 0.2)
