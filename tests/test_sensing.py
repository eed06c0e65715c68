"""Noisy obstacle sensing and the Kalman tracker."""

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from usv_mujoco.suite import constants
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
    sensor = ObstacleSensor(0.0, "none", constants.CONTROL_TIMESTEP_S, envs=1, obstacles=2)
    truth = np.array([[[1.0, 2.0], [3.0, 4.0]]])
    rng = [np.random.RandomState(0)]
    np.testing.assert_array_equal(sensor.reset([0], truth, rng), truth)
    np.testing.assert_array_equal(sensor.observe(truth, rng), truth)


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="valid trackers"):
        ObstacleSensor(0.1, "ukf", 0.2, 1, 3)
    with pytest.raises(ValueError, match="sensor_noise_std"):
        ObstacleSensor(-0.1, "none", 0.2, 1, 3)


def filterpy_tracker(first: np.ndarray, dt: float, noise_std: float) -> KalmanFilter:
    """The constant-velocity filter as filterpy's own KalmanFilter runs it."""
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
    kf.H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)
    q = Q_discrete_white_noise(dim=2, dt=dt, var=0.5**2)
    kf.Q = np.zeros((4, 4))
    kf.Q[np.ix_([0, 2], [0, 2])] = q
    kf.Q[np.ix_([1, 3], [1, 3])] = q
    kf.R = np.eye(2) * noise_std**2
    kf.x = np.array([first[0], first[1], 0.0, 0.0])
    kf.P = np.diag([noise_std**2, noise_std**2, 1.0, 1.0])
    return kf


def test_tracker_gives_filterpys_numbers_for_a_batch():
    dt, noise = constants.CONTROL_TIMESTEP_S, 0.2
    envs, n = 5, 3
    truth = np.cumsum(np.random.default_rng(7).normal(scale=0.2, size=(80, envs, n, 2)), axis=0)
    sensor = ObstacleSensor(noise, "kalman", dt, envs, n)
    randoms = [np.random.RandomState(s) for s in range(envs)]
    mirrors = [np.random.RandomState(s) for s in range(envs)]  # the same noise, drawn again
    sensor.reset(list(range(envs)), truth[0], randoms)
    first = [truth[0, e] + mirrors[e].normal(0.0, noise, size=(n, 2)) for e in range(envs)]
    filters = [[filterpy_tracker(first[e][k], dt, noise) for k in range(n)] for e in range(envs)]
    for t in range(1, 80):
        tracked = sensor.observe(truth[t], randoms)
        for e in range(envs):
            measured = truth[t, e] + mirrors[e].normal(0.0, noise, size=(n, 2))
            for k in range(n):
                kf = filters[e][k]
                kf.predict()
                kf.update(measured[k])
                np.testing.assert_allclose(tracked[e, k], kf.x[:2], rtol=1e-12, atol=1e-12)


def test_one_environment_resets_without_touching_the_others():
    truth = np.random.default_rng(3).normal(size=(10, 3, 3, 2))

    def sensor_and_randoms(envs):
        return ObstacleSensor(0.2, "kalman", 0.2, envs, 3), [
            np.random.RandomState(s) for s in range(envs)]

    batch, randoms = sensor_and_randoms(3)
    twin, twin_randoms = sensor_and_randoms(3)
    fresh, fresh_randoms = sensor_and_randoms(1)
    batch.reset([0, 1, 2], truth[0], randoms)
    twin.reset([0, 1, 2], truth[0], twin_randoms)
    for t in range(1, 5):
        batch.observe(truth[t], randoms)
        twin.observe(truth[t], twin_randoms)
    batch.reset([1], truth[5, 1:2], [np.random.RandomState(0)])
    fresh.reset([0], truth[5, 1:2], fresh_randoms)
    for t in range(6, 10):
        seen = batch.observe(truth[t], [randoms[0], fresh_randoms[0], randoms[2]])
        untouched = twin.observe(truth[t], twin_randoms)
        np.testing.assert_array_equal(seen[[0, 2]], untouched[[0, 2]])
