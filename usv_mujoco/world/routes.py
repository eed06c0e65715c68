"""A* routes over the arena: an 8-connected grid with Euclidean edge costs and heuristic.

Used by the obstacle traffic (each obstacle's path to its destination) and by the A* + ORCA
planner (the vessel's path to the goal). Paths between grid cells are cached: scenes draw their
routes from a few thousand cell pairs.
"""

from __future__ import annotations

import functools
import math

import networkx as nx
import numpy as np


@functools.lru_cache(maxsize=4)
def _grid_graph(half_size: float, resolution: float) -> nx.Graph:
    n = int(round(2 * half_size / resolution)) + 1
    graph = nx.grid_2d_graph(n, n)
    diagonal = math.sqrt(2.0)
    nx.set_edge_attributes(graph, 1.0, "weight")
    for i in range(n - 1):
        for j in range(n - 1):
            graph.add_edge((i, j), (i + 1, j + 1), weight=diagonal)
            graph.add_edge((i + 1, j), (i, j + 1), weight=diagonal)
    return graph


@functools.lru_cache(maxsize=4096)
def _astar_cells(
    start: tuple[int, int], goal: tuple[int, int], half_size: float, resolution: float
) -> tuple[tuple[int, int], ...]:
    """Grid cells of the A* path (cached: scenes draw from a few thousand cell pairs)."""

    def heuristic(a: tuple[int, int], b: tuple[int, int]) -> float:
        return math.hypot(a[0] - b[0], a[1] - b[1])

    graph = _grid_graph(half_size, resolution)
    return tuple(nx.astar_path(graph, start, goal, heuristic=heuristic, weight="weight"))


def _cells(points: np.ndarray, half_size: float, resolution: float) -> list[tuple[int, int]]:
    """The grid cells nearest ``points`` (m, 2), clipped to the grid (ties round to even, as
    numpy's rint; plain Python, faster than numpy for the few points of a reset)."""
    n = int(round(2 * half_size / resolution)) + 1
    return [(min(max(round((x + half_size) / resolution), 0), n - 1),
             min(max(round((y + half_size) / resolution), 0), n - 1))
            for x, y in points.tolist()]


@functools.lru_cache(maxsize=4096)
def _inner_points(start: tuple[int, int], goal: tuple[int, int], half_size: float,
                  resolution: float) -> np.ndarray:
    """The A* path's cells between its end cells, in metres (read-only, cached)."""
    cells = _astar_cells(start, goal, half_size, resolution)
    points = np.array(cells[1:-1], dtype=float).reshape(-1, 2) * resolution - half_size
    points.flags.writeable = False
    return points


def astar_routes(starts: np.ndarray, goals: np.ndarray, half_size: float,
                 resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The grid waypoints between each of ``starts`` (m, 2) and its goal in ``goals`` (m, 2),
    ends excluded: all of them concatenated (M, 2) in metres, and how many each has (m,)."""
    starts, goals = (np.asarray(a, dtype=float).reshape(-1, 2) for a in (starts, goals))
    inner = [_inner_points(a, b, half_size, resolution)
             for a, b in zip(_cells(starts, half_size, resolution),
                             _cells(goals, half_size, resolution), strict=True)]
    return np.concatenate(inner), np.array([len(points) for points in inner])


def astar_paths(starts: np.ndarray, goals: np.ndarray, half_size: float,
                resolution: float) -> list[np.ndarray]:
    """Waypoints (k, 2) in metres from each of ``starts`` (m, 2) to its goal in ``goals``
    (m, 2) over the arena grid, both ends included."""
    starts, goals = (np.asarray(a, dtype=float).reshape(-1, 2) for a in (starts, goals))
    inner, counts = astar_routes(starts, goals, half_size, resolution)
    pieces = np.split(inner, np.cumsum(counts)[:-1])
    return [np.concatenate([start[None], points, goal[None]])
            for start, points, goal in zip(starts, pieces, goals, strict=True)]


def astar_path(
    start: np.ndarray, goal: np.ndarray, half_size: float, resolution: float
) -> np.ndarray:
    """Waypoints (k, 2) in metres from ``start`` to ``goal`` over the arena grid, both included."""
    return astar_paths(start, goal, half_size, resolution)[0]
