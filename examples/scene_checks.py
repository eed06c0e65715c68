"""Two figures of the scenes that their tests only bound: tracker accuracy, obstacle spacing.

Prints the obstacle-position RMSE with and without the Kalman tracker at 0.2 m noise (the
scenario of ``tests/test_sensing.py``, which asserts at least 30% lower), and the closest
centre distance between obstacles over 1000 seeded episodes (the scenario of
``tests/test_suite.py``, which asserts more than the 1 m sum of radii).

    python examples/scene_checks.py
"""

from __future__ import annotations

import itertools

import numpy as np

from usv_mujoco import suite
from usv_mujoco.suite import constants


def tracker_rmse(tracker: str, episodes: int = 5, steps: int = 100) -> float:
    """RMSE (m) of the observed obstacle positions against the true ones."""
    env = suite.load("usv", "path_planning", task_kwargs={
        "random": 0, "sensor_noise_std": 0.2, "tracker": tracker,
        "terminate_on_collision": False,
    })
    errors = []
    for _ in range(episodes):
        env.reset()
        for _ in range(steps):
            seen = env.step(2).observation["obstacle_positions"][:, -1]
            errors.append(seen - env.physics.obstacle_positions())
    return float(np.sqrt(np.mean(np.square(errors))))


def closest_obstacle_distance(episodes: int = 1000, seconds: float = 30.0) -> float:
    """Smallest centre distance (m) between two obstacles over seeded episodes."""
    env = suite.load("usv", "path_planning", task_kwargs={"random": 7})
    closest = np.inf
    for _ in range(episodes):
        env.reset()
        traffic = env.task.traffic
        for _ in range(round(seconds / constants.CONTROL_TIMESTEP_S)):
            traffic.step(constants.CONTROL_TIMESTEP_S)
            for i, j in itertools.combinations(range(traffic.count), 2):
                closest = min(closest, float(np.linalg.norm(
                    traffic.positions[0, i] - traffic.positions[0, j])))
    return closest


def main() -> None:
    raw, tracked = tracker_rmse("none"), tracker_rmse("kalman")
    print(f"obstacle position RMSE at 0.2 m noise: raw {raw:.3f} m, Kalman {tracked:.3f} m "
          f"({100 * (1 - tracked / raw):.0f}% lower)")
    print(f"closest obstacle centre distance in 1000 episodes: "
          f"{closest_obstacle_distance():.3f} m (contact at 1.0 m)")


if __name__ == "__main__":
    main()
