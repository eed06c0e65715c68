"""`SceneDraws`: new episodes' scenes, each from its environment's ``numpy.random.RandomState``.

An episode draws its numbers in the single environment's order (`episode_uniforms`), all of
them uniforms: ``uniform(low, high)`` is ``low + (high - low) * random_sample()``, the same
bits, so an episode's uniforms come from one ``random_sample`` call and k episodes' are scaled
together, whatever k (restarts are drawn for all the environments that restart at once).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from usv_mujoco.suite import constants
from usv_mujoco.suite.scenes import SceneSpec
from usv_mujoco.vessel.native import Specialized
from usv_mujoco.vessel.waves import SeaState, WaveField
from usv_mujoco.vessel.wind import WindField, WindRealization

N_OBSTACLES = len(constants.OBSTACLE_START_CENTRES_M)
_START_CENTRES_M = np.asarray(constants.OBSTACLE_START_CENTRES_M)
_END_CENTRES_M = np.asarray(constants.OBSTACLE_END_CENTRES_M)
_PARKING_M = np.asarray(constants.OBSTACLE_PARKING_M, dtype=float)
_GOAL_Y_M = float(constants.GOAL_CENTRE_Y_M)
NO_GOAL_M = (0.0, 100.0)
"""The goal centre of a scene without a goal (out of the arena)."""


class SceneLayout(NamedTuple):
    """Where `scene_arrays` finds a scene's numbers among an episode's uniforms: a column
    index, or -1 where the scene fixes the number (to the value given)."""

    y_column: int
    """The start y's column (-1: ``start_y_m``)."""
    start_y_m: float
    """The fixed start y (m)."""
    goal_column: int
    """The goal x's column (-1: no goal, `NO_GOAL_M`)."""
    obstacle_column: int
    """The first of the obstacles' 4 n offsets, starts then ends (-1: parked)."""
    current_column: int
    """The current's speed, then its direction (-1: not random)."""


def episode_uniforms(spec: SceneSpec, max_random_current: float
                     ) -> tuple[np.ndarray, np.ndarray, SceneLayout]:
    """(low, high - low) of each uniform an episode of ``spec`` draws, in the single
    environment's order: the start x, y (where the scene draws it), the goal's x (where it has
    one), the obstacles' start then end offsets (where it has them), the current's speed and
    direction (where it is random); and where the scene's numbers sit among them."""
    ranges = [spec.start_x_m]

    def column(drawn: bool, *added) -> int:
        """The column the ``added`` ranges start at, appended where ``drawn``; else -1."""
        if not drawn:
            return -1
        ranges.extend(added)
        return len(ranges) - len(added)

    fixed_y = isinstance(spec.start_y_m, float)
    half = 0.5 * constants.OBSTACLE_SQUARE_SIDE_M
    layout = SceneLayout(column(not fixed_y, spec.start_y_m),
                         float(spec.start_y_m) if fixed_y else 0.0,
                         column(spec.has_goal, constants.GOAL_CENTRE_X_M),
                         column(spec.has_obstacles, *[(-half, half)] * (4 * N_OBSTACLES)),
                         column(max_random_current > 0, (0.0, max_random_current),
                                (-math.pi, math.pi)))
    low, high = (np.array([float(bound[side]) for bound in ranges]) for side in (0, 1))
    return low, high - low, layout


class SceneDraws:
    """Draws the scenes of ``spec``'s new episodes: the current fixed at ``fixed_current``
    (m/s, None: still water) or random up to ``max_random_current`` (m/s) when that is > 0."""

    def __init__(self, spec: SceneSpec, max_random_current: float,
                 fixed_current: tuple[float, float] | None) -> None:
        self.spec = spec
        self.max_random_current = max_random_current
        self.fixed_current = fixed_current
        self._low, self._span, self._layout = episode_uniforms(spec, max_random_current)
        self._scenes = Specialized(scene_arrays)

    def draw(self, randoms: Sequence[np.random.RandomState]) -> tuple[np.ndarray, ...]:
        """The k new episodes' scenes, one from each of ``randoms``: the vessels' starts x, y
        (k,), the goal centres (k, 2), the obstacles' starts and ends (k, n, 2), the currents
        (k, 2) (m, m/s)."""
        samples = np.array([random.random_sample(len(self._low)) for random in randoms])
        uniforms, x, y, goals, starts, ends = self._scenes(samples, self._low, self._span,
                                                           self._layout)
        current = self._layout.current_column
        if current >= 0:
            waters = np.array([(speed * math.cos(angle), speed * math.sin(angle))
                               for speed, angle in uniforms[:, current:current + 2].tolist()])
        else:
            waters = np.full((len(randoms), 2), self.fixed_current or (0.0, 0.0))
        return x, y, goals, starts, ends, waters


@njit(cache=True)
def scene_arrays(samples, low, span, layout: SceneLayout):
    """The k episodes' uniforms (``low + span * samples``, (k, m)) and the scenes they make:
    start x, y (k,), goal centres (k, 2), obstacle starts and ends (k, n, 2) (m). Compiled:
    the same arithmetic as numpy's, without a dozen small array calls per restart."""
    k, n = samples.shape[0], _START_CENTRES_M.shape[0]
    uniforms = np.empty(samples.shape)
    for j in range(k):
        for c in range(samples.shape[1]):
            uniforms[j, c] = low[c] + span[c] * samples[j, c]
    x, y, goals = np.empty(k), np.empty(k), np.empty((k, 2))
    starts, ends = np.empty((k, n, 2)), np.empty((k, n, 2))
    for j in range(k):
        x[j] = uniforms[j, 0]
        y[j] = layout.start_y_m if layout.y_column < 0 else uniforms[j, layout.y_column]
        if layout.goal_column < 0:
            goals[j, 0], goals[j, 1] = NO_GOAL_M
        else:
            goals[j, 0], goals[j, 1] = uniforms[j, layout.goal_column], _GOAL_Y_M
        for o in range(n):
            for axis in range(2):
                if layout.obstacle_column < 0:
                    starts[j, o, axis] = ends[j, o, axis] = _PARKING_M[o, axis]
                else:
                    offset = layout.obstacle_column + 2 * o + axis
                    starts[j, o, axis] = _START_CENTRES_M[o, axis] + uniforms[j, offset]
                    ends[j, o, axis] = _END_CENTRES_M[o, axis] + uniforms[j, offset + 2 * n]
    return uniforms, x, y, goals, starts, ends


class Surroundings(NamedTuple):
    """The water and the air each episode draws its own of."""

    fixed_current: tuple[float, float] | None
    """A fixed uniform current (east, north) in m/s, or None."""
    max_random_current: float
    """Or a current drawn per episode up to this speed (m/s); 0: none."""
    wind: WindField | None = None
    """The wind each episode draws gusts of, or None."""
    sea: SeaState | None = None
    """The sea state each episode draws waves of, or None."""


class EpisodeWeather(NamedTuple):
    """The wind and the sea one episode drew (`SceneCore.episode_weather`)."""

    wind: WindRealization | None = None
    """The episode's wind (mean and gusts), or None in calm air."""
    waves: WaveField | None = None
    """The episode's sea (its component waves, clock 0 at the reset), or None in calm water."""


CALM = EpisodeWeather()
"""No wind and no waves."""


def draw_weather(wind: WindField | None, sea: SeaState | None, draft_m: float,
                 random: np.random.RandomState) -> tuple[EpisodeWeather, tuple]:
    """One episode's wind and sea, drawn from ``random`` after its scene (a hull of draft
    ``draft_m``): the `EpisodeWeather` and `ArenaPhysics.set_weather`'s rows."""
    drawn_wind = None if wind is None else wind.realize(random)
    waves = None if sea is None else sea.realize(random)
    rows = ((0.0, 0.0) if drawn_wind is None else drawn_wind.mean_velocity,
            None if drawn_wind is None else drawn_wind.gust_rows(),
            None if waves is None else waves.rows(draft_m))
    return EpisodeWeather(drawn_wind, waves), rows
