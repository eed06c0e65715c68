"""Obstacle traffic: A* paths and ORCA-mediated motion."""

import numpy as np
import pytest

from usv_mujoco.world.routes import RouteTable, _astar_cells, astar_path, nearest_cell
from usv_mujoco.world.traffic import MAX_CROWD, ObstacleTraffic, TrafficConfig

CONFIG = TrafficConfig(
    radius_m=0.5, cruise_speed_m_s=1.0, arena_half_size_m=10.0, grid_resolution_m=1.0,
    lookahead_m=1.5, orca_time_horizon_s=2.0, orca_neighbor_dist_m=6.0,
    orca_safety_margin_m=0.05,
)


def test_astar_path_runs_from_start_to_end_in_grid_steps():
    start, end = np.array([0.3, 6.2]), np.array([-0.4, -5.9])
    path = astar_path(start, end, 10.0, 1.0)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], end)
    steps = np.linalg.norm(np.diff(path[1:-1], axis=0), axis=1)
    assert np.all(steps <= np.sqrt(2) + 1e-9)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert length < 1.1 * np.linalg.norm(end - start), "near-shortest on an empty grid"


def test_a_route_table_searches_each_pair_of_cells_once_and_keeps_networkx_routes():
    table = RouteTable(10.0, 1.0)
    rng = np.random.default_rng(5)
    starts, goals = rng.uniform(-11.0, 11.0, (2, 40, 2))  # some beyond the grid: clipped
    pairs = table.pairs(starts, goals)
    assert pairs.shape == (40,)
    first = table.arrays().first.copy()
    np.testing.assert_array_equal(table.pairs(starts[::-1], goals[::-1]), pairs[::-1])
    np.testing.assert_array_equal(table.arrays().first, first)  # nothing searched again
    for (a, b), pair in zip(zip(starts, goals, strict=True), pairs.tolist(), strict=True):
        cells = [tuple(min(max(round((v + 10.0) / 1.0), 0), 20) for v in point)
                 for point in (a, b)]
        expected = np.array(_astar_cells(*cells, 10.0, 1.0)[1:-1], float).reshape(-1, 2) - 10.0
        np.testing.assert_array_equal(table.inner(pair), expected)
        assert len(expected) + 2 <= table.longest


def test_nearest_cells_round_ties_to_even_as_python_does():
    for x in (-10.5, -0.5, 0.5, 1.5, 2.5, 9.5, 10.4, 11.0, -12.0):
        assert nearest_cell(x, 10.0, 1.0, 21) == min(max(round(x + 10.0), 0), 20)


def crowd(starts, ends, envs=1):
    traffic = ObstacleTraffic(CONFIG, envs, len(starts))
    traffic.reset(list(range(envs)), np.array([starts] * envs, float),
                  np.array([ends] * envs, float))
    return traffic


def test_lone_obstacle_cruises_to_its_end_and_stops():
    traffic = crowd([[0.0, 6.0]], [[0.0, -6.0]])
    speeds = []
    for _ in range(100):
        speeds.append(np.linalg.norm(traffic.step(0.2)))
    assert max(speeds) <= 1.0 + 1e-9 and np.median(speeds[:40]) > 0.95
    np.testing.assert_allclose(traffic.positions[0, 0], [0.0, -6.0], atol=0.05)
    assert speeds[-1] < 1e-3


def test_head_on_obstacles_give_way():
    traffic = crowd([[0.0, 5.0], [0.05, -5.0]], [[0.0, -5.0], [0.05, 5.0]])
    closest = np.inf
    for _ in range(120):
        traffic.step(0.2)
        gap = traffic.positions[0, 0] - traffic.positions[0, 1]
        closest = min(closest, np.linalg.norm(gap))
    assert closest > 1.0
    np.testing.assert_allclose(traffic.positions[0], [[0.0, -5.0], [0.05, 5.0]], atol=0.3)


def test_crowds_of_a_batch_move_independently_and_reset_alone():
    rng = np.random.default_rng(0)
    starts = np.array([[0.0, 6.0], [5.0, 5.0], [-5.0, 5.0]]) + rng.uniform(-1, 1, (4, 3, 2))
    ends = np.array([[0.0, -6.0], [-5.0, -5.0], [5.0, -5.0]]) + rng.uniform(-1, 1, (4, 3, 2))
    batch = ObstacleTraffic(CONFIG, 4, 3)
    batch.reset([0, 1, 2, 3], starts, ends)
    alone = ObstacleTraffic(CONFIG, 1, 3)
    alone.reset([0], starts[2:3], ends[2:3])
    for k in range(60):
        if k == 30:  # a new crowd in env 1 leaves env 2 as it was
            batch.reset([1], starts[:1], ends[:1])
        batch.step(0.2)
        alone.step(0.2)
        np.testing.assert_array_equal(batch.positions[2], alone.positions[0])
        np.testing.assert_array_equal(batch.velocities[2], alone.velocities[0])


def test_a_crowd_larger_than_the_scratch_record_is_refused() -> None:
    """`move_crowd` works in a `CROWD_SCRATCH` record of `MAX_CROWD` rows: more is an error."""
    with pytest.raises(ValueError, match=rf"obstacles must be an integer in \[1, {MAX_CROWD}\]"):
        ObstacleTraffic(CONFIG, 2, MAX_CROWD + 1)
    assert ObstacleTraffic(CONFIG, 2, MAX_CROWD).count == MAX_CROWD
