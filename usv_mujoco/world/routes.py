"""A* routes over the arena: an 8-connected grid with Euclidean edge costs and heuristic.

Used by the obstacle traffic (each obstacle's path to its destination) and by the A* + ORCA
planner (the vessel's path to the goal). A route joins the grid cells nearest its two ends;
each pair of cells is searched once per process (networkx's A*) and kept in the grid's
`RouteTable`, whose arrays compiled code reads: a new episode's obstacles find their routes
there without Python.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import networkx as nx
import numpy as np
from numba import njit


@functools.lru_cache(maxsize=4)
def _grid_graph(half_size: float, resolution: float) -> nx.Graph:
    n = grid_side(half_size, resolution)
    graph = nx.grid_2d_graph(n, n)
    diagonal = math.sqrt(2.0)
    nx.set_edge_attributes(graph, 1.0, "weight")
    for i in range(n - 1):
        for j in range(n - 1):
            graph.add_edge((i, j), (i + 1, j + 1), weight=diagonal)
            graph.add_edge((i + 1, j), (i, j + 1), weight=diagonal)
    return graph


def _astar_cells(start: tuple[int, int], goal: tuple[int, int], half_size: float,
                 resolution: float) -> list[tuple[int, int]]:
    """Grid cells of the A* path from cell ``start`` to cell ``goal``, both included."""

    def heuristic(a: tuple[int, int], b: tuple[int, int]) -> float:
        return math.hypot(a[0] - b[0], a[1] - b[1])

    graph = _grid_graph(half_size, resolution)
    return nx.astar_path(graph, start, goal, heuristic=heuristic, weight="weight")


def grid_side(half_size: float, resolution: float) -> int:
    """Cells along each side of the grid over a square arena of half side ``half_size`` (m)."""
    return int(round(2 * half_size / resolution)) + 1


@njit(cache=True)
def nearest_cell(x: float, half_size: float, resolution: float, side: int) -> int:
    """The grid index nearest coordinate ``x`` (m), clipped to the grid (ties to even)."""
    return min(max(int(np.rint((x + half_size) / resolution)), 0), side - 1)


@njit(cache=True)
def _cell_pairs(starts, goals, half_size: float, resolution: float, side: int, first,
                pairs) -> int:
    """Each of ``starts`` (m, 2) and its goal in ``goals`` as a pair of cells into ``pairs``
    (m,) (start cell * cells + goal cell, a cell i * side + j); returns how many of them
    ``first`` has no route for yet."""
    cells, missing = side * side, 0
    for p in range(len(starts)):
        start = (nearest_cell(starts[p, 0], half_size, resolution, side) * side
                 + nearest_cell(starts[p, 1], half_size, resolution, side))
        goal = (nearest_cell(goals[p, 0], half_size, resolution, side) * side
                + nearest_cell(goals[p, 1], half_size, resolution, side))
        pairs[p] = start * cells + goal
        missing += first[pairs[p]] < 0
    return missing


class RouteArrays(NamedTuple):
    """A `RouteTable`'s arrays, for compiled code: the route of cell pair q is ``count[q]``
    points from ``points[first[q]]``."""

    first: np.ndarray
    """Where each pair's route starts in ``points`` (cells * cells,); -1: not searched yet."""
    count: np.ndarray
    """How many points each pair's route has between its ends (cells * cells,)."""
    points: np.ndarray
    """The routes' grid points between their ends (M, 2) (m)."""


class RouteTable:
    """The A* routes between the cells of one grid, each searched once (`_astar_cells`)."""

    def __init__(self, half_size: float, resolution: float) -> None:
        self.half_size, self.resolution = float(half_size), float(resolution)
        self.side = grid_side(half_size, resolution)
        cells = self.side * self.side
        self._first = np.full(cells * cells, -1, dtype=np.int64)
        self._count = np.zeros(cells * cells, dtype=np.int64)
        self._points = np.zeros((64, 2))
        self._used = 0

    @property
    def longest(self) -> int:
        """The most points a route has, its ends included: the grid's side, as a shortest path
        on an open 8-connected grid moves max(|di|, |dj|) cells."""
        return self.side

    def pairs(self, starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The cell pair of each of ``starts`` (..., 2) and its goal in ``goals`` (..., 2), of
        shape ``starts.shape[:-1]``, every one's route searched."""
        ends = [np.ascontiguousarray(a, dtype=float).reshape(-1, 2) for a in (starts, goals)]
        pairs = np.empty(len(ends[0]), dtype=np.int64)
        if _cell_pairs(*ends, self.half_size, self.resolution, self.side, self._first, pairs):
            for pair in np.unique(pairs[self._first[pairs] < 0]).tolist():
                self._search(pair)
        return pairs.reshape(np.shape(starts)[:-1])

    def arrays(self) -> RouteArrays:
        """The table's arrays (``points`` is replaced as it grows: take them anew each call)."""
        return RouteArrays(self._first, self._count, self._points)

    def inner(self, pair: int) -> np.ndarray:
        """The route of cell pair ``pair`` (`pairs`) between its ends (k, 2) (m), a copy."""
        first = self._first[pair]
        return self._points[first:first + self._count[pair]].copy()

    def _search(self, pair: int) -> None:
        start, goal = divmod(pair, self.side * self.side)
        cells = _astar_cells(divmod(start, self.side), divmod(goal, self.side), self.half_size,
                             self.resolution)
        if len(cells) > self.longest:
            raise RuntimeError(f"an A* route of {len(cells)} cells on a grid of side "
                               f"{self.side}: the grid is not open")
        inner = np.array(cells[1:-1], dtype=float).reshape(-1, 2) * self.resolution
        inner -= self.half_size
        if self._used + len(inner) > len(self._points):
            grown = np.zeros((2 * len(self._points) + len(inner), 2))
            grown[:self._used] = self._points[:self._used]
            self._points = grown
        self._points[self._used:self._used + len(inner)] = inner
        self._count[pair] = len(inner)
        self._first[pair] = self._used
        self._used += len(inner)


@functools.lru_cache(maxsize=4)
def route_table(half_size: float, resolution: float) -> RouteTable:
    """The process's `RouteTable` of the grid over an arena of half side ``half_size`` (m) in
    cells of ``resolution`` (m)."""
    return RouteTable(half_size, resolution)


def astar_path(
    start: np.ndarray, goal: np.ndarray, half_size: float, resolution: float
) -> np.ndarray:
    """Waypoints (k, 2) in metres from ``start`` to ``goal`` over the arena grid, both included."""
    start, goal = (np.asarray(a, dtype=float).reshape(2) for a in (start, goal))
    table = route_table(float(half_size), float(resolution))
    return np.concatenate([start[None], table.inner(int(table.pairs(start, goal))), goal[None]])
