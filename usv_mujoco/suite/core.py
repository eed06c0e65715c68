"""`SceneCore`: the task logic of one scene for E environments, stepped by one compiled kernel.

One implementation for the single environment (E = 1) and a batch: the scene draws (Python,
from each environment's ``numpy.random.RandomState`` in a single environment's order), and one
call of the compiled `control_step` per control step and sub-batch (`Part`: consecutive
environments in a MuJoCo model of their own, stepped on threads of their own by a
`usv_mujoco.suite.handoff.Crew`), which for every active environment runs the autopilot, the
obstacle traffic, the physics substeps (`usv_mujoco.suite.physics`), sensing, the episode's
flags and the reward. Environment i's numbers do not depend on the others, nor on the split.
Each environment's state is one record of `ENV` in `SceneCore.state`; the kernels take named
records (`SceneRecords`, `SceneArrays`, `EpisodeDraws`: `usv_mujoco.suite.arguments`) through
`Specialized` calls, which skip numba's typing of them on every call; a part's step from
Python hands them over held in one object (`step_held`), which skips unboxing their arrays.

Masks: ``active`` (E,) marks the environments that step; the others (just reset, or left out
of the step) stay exactly as they are: no noise drawn, autopilot and tracks kept.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from usv_mujoco.suite import constants
from usv_mujoco.suite.arguments import (
    EpisodeDraws,
    HeldArguments,
    SceneArrays,
    SceneRecords,
    hold,
)
from usv_mujoco.suite.draws import (
    CALM,
    N_OBSTACLES,
    EpisodeWeather,
    SceneDraws,
    Surroundings,
    draw_weather,
)
from usv_mujoco.suite.observations import OBSERVATION, observe
from usv_mujoco.suite.outcomes import EpisodeFlags
from usv_mujoco.suite.physics import (
    STABLE,
    UNSTABLE,
    Part,
    by_part,
    place_vessel,
    raise_unstable,
    substeps,
)
from usv_mujoco.suite.scenes import SceneSpec, scene_record
from usv_mujoco.vessel.autopilot import command, pilot_record
from usv_mujoco.vessel.coupling import to_body
from usv_mujoco.vessel.native import Specialized, announce_compilation
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.thrusters import state_command
from usv_mujoco.world.routes import RouteArrays
from usv_mujoco.world.sensing import ObstacleSensor, sense, start_tracks
from usv_mujoco.world.traffic import (
    CrowdArrays,
    ObstacleTraffic,
    TrafficConfig,
    crowd_scratch,
    move_crowd,
    start_crowds,
)

if TYPE_CHECKING:
    from usv_mujoco.suite.handoff import Crew

TRAFFIC = TrafficConfig(
    radius_m=constants.OBSTACLE_RADIUS_M,
    cruise_speed_m_s=constants.OBSTACLE_MAX_SPEED_M_S,
    arena_half_size_m=constants.ARENA_HALF_SIZE_M,
    grid_resolution_m=constants.ASTAR_GRID_RESOLUTION_M,
    lookahead_m=constants.PATH_LOOKAHEAD_M,
    orca_time_horizon_s=constants.OBSTACLE_ORCA_TIME_HORIZON_S,
    orca_neighbor_dist_m=constants.OBSTACLE_ORCA_NEIGHBOR_DIST_M,
    orca_safety_margin_m=constants.OBSTACLE_ORCA_SAFETY_MARGIN_M,
)
"""How the scenes' obstacles plan, move and avoid each other."""

TERMS = ("collision", "success", "near_miss", "progress")
"""The reward's cases, in the order they take precedence."""
COLLISION, SUCCESS, NEAR_MISS, PROGRESS = range(len(TERMS))
"""The reward cases' codes: their indices in `TERMS` (an `ENV` record's ``case``)."""
NO_CASE = -1
"""An `ENV` record's ``case`` before its episode's first step."""
_START_HEADING_RAD = constants.USV_START_HEADING_RAD
_OBSTACLE_RADIUS_M = constants.OBSTACLE_RADIUS_M
FLAGS = ("collided", "left_arena", "goal_reached", "obstacles_passed", "path_length_m",
         "steps", "time_s", "time_to_goal_s", "min_clearance_m")
"""The `EpisodeFlags` fields an `ENV` record holds."""

ENV = np.dtype([
    ("course", "f8"), ("pilot", "f8", 2), ("heading", "f8"), ("body_velocity", "f8", 3),
    ("own_history", "f8", (3, 2)), ("obstacle_history", "f8", (N_OBSTACLES, 3, 2)),
    ("goal", "f8", 2),
    ("collided", "b1"), ("left_arena", "b1"), ("goal_reached", "b1"),
    ("obstacles_passed", "b1"), ("path_length_m", "f8"), ("steps", "i8"), ("time_s", "f8"),
    ("time_to_goal_s", "f8"), ("min_clearance_m", "f8"),
    ("terms", "f8", len(TERMS)), ("case", "i8"), ("reward", "f8"),
    ("terminal", "b1"), ("previous_y", "f8"), ("previous_goal_distance", "f8"),
    ("in_contact", "b1"),
])
"""One environment's scene state: the course commanded at the last step (rad), the autopilot's
memory, heading (rad) and body velocity (u, v, r) after it, own (x, y) at t-2, t-1, t, sensed
obstacle (x, y) at t-2, t-1, t, the goal centre (m), the episode's `EpisodeFlags` fields, the
last step's reward by case (`TERMS`) and the case that applied (-1: none yet), the reward,
whether the step ended the episode, and what the next step's progress and contact are measured
from."""

_GOAL_HALF_X_M, _GOAL_HALF_Y_M = (0.5 * side for side in constants.GOAL_SIZE_M)


@njit(cache=True)
def goal_distance(x: float, y: float, goal_x: float, goal_y: float) -> float:
    """Distance from a vessel's centre (x, y) to its goal rectangle centred at (goal_x, goal_y)
    (0 inside it), m."""
    gap_x = abs(x - goal_x) - _GOAL_HALF_X_M
    gap_y = abs(y - goal_y) - _GOAL_HALF_Y_M
    return math.hypot(max(gap_x, 0.0), max(gap_y, 0.0))


@njit(cache=True)
def _vessel_state(slot, qpos, qvel) -> tuple[float, float, float, float, float, float]:
    """(x, y, psi, u, v, r) of one vessel: its body origin's pose and body velocity."""
    psi = qpos[slot.qpos[2]]
    u, v = to_body(math.cos(psi), math.sin(psi), qvel[slot.dof[0]], qvel[slot.dof[1]])
    return qpos[slot.qpos[0]], qpos[slot.qpos[1]], psi, u, v, qvel[slot.dof[2]]


@njit(cache=True)
def _score(sc, env, x: float, y: float, nearest: float, contact: bool,
           highest_obstacle: float) -> None:
    """The step's reward by case (the first case that applies) and whether it ends."""
    touching = sc.has_obstacles and (nearest <= sc.contact_distance or contact)
    new_contact = touching and not env.in_contact
    env.in_contact = touching
    left = abs(x) > sc.arena_half_size or abs(y) > sc.arena_half_size
    collision = left or new_contact
    terminal = left or (new_contact and sc.terminate_on_collision)
    env.left_arena = env.left_arena or left
    env.collided = env.collided or collision
    distance = goal_distance(x, y, env.goal[0], env.goal[1])
    if sc.has_goal and not env.goal_reached and distance <= sc.hull_radius:
        env.goal_reached = True
        env.time_to_goal_s = env.time_s
    passing = False
    if sc.has_obstacles and not (env.obstacles_passed or env.collided):
        if y > highest_obstacle:
            env.obstacles_passed = passing = True
    objective = env.obstacles_passed if sc.pass_obstacles else env.goal_reached
    success = objective and not collision
    bonus = (passing and not collision) if sc.bonus_on_passing else success
    near_miss = (sc.contact_distance < nearest < sc.contact_distance + sc.near_miss_margin
                 and not (collision or bonus))
    if sc.pass_obstacles:
        gain = sc.progress_gain * (y - env.previous_y) - sc.step_cost
    else:
        gain = sc.progress_gain * (env.previous_goal_distance - distance) - sc.step_cost
    if collision:
        case, reward = COLLISION, sc.collision
    elif bonus:
        case, reward = SUCCESS, sc.success
    elif near_miss:
        case, reward = NEAR_MISS, sc.near_miss
    else:
        case, reward = PROGRESS, gain
    for k in range(len(env.terms)):
        env.terms[k] = 0.0
    env.terms[case] = reward
    env.case = case
    env.reward = reward
    env.terminal = terminal or success
    env.previous_y = y
    env.previous_goal_distance = distance


@njit(cache=True)
def _observe_env(env, out) -> None:
    observe(env.own_history, env.heading, env.body_velocity, env.obstacle_history, env.goal,
            out)


@njit(cache=True)
def _after_physics(sc, tracker, env, vessel_state, contact: bool, positions, sensed,
                   observation) -> None:
    """One environment's flags, observation and reward after the physics step, from its
    vessel's (x, y, psi, u, v, r), its contact, its obstacles' true positions and ``sensed``:
    its (tracks, sensor noise, an (n, 2) array the sensed positions are written into)."""
    x, y, psi, u, v, r = vessel_state
    tracks, noise, observed = sensed
    history = env.own_history
    env.path_length_m += math.hypot(x - history[2, 0], y - history[2, 1])
    env.steps += 1
    env.time_s = env.steps * sc.control_timestep
    for k in range(2):
        history[k, 0], history[k, 1] = history[k + 1, 0], history[k + 1, 1]
    history[2, 0], history[2, 1] = x, y
    env.heading = psi
    env.body_velocity[0], env.body_velocity[1], env.body_velocity[2] = u, v, r
    nearest, highest = math.inf, -math.inf
    if sc.has_obstacles:
        sense(tracker, tracks, positions, noise, observed)
        seen = env.obstacle_history
        for k in range(len(positions)):
            for t in range(2):
                seen[k, t, 0], seen[k, t, 1] = seen[k, t + 1, 0], seen[k, t + 1, 1]
            seen[k, 2, 0], seen[k, 2, 1] = observed[k, 0], observed[k, 1]
            nearest = min(nearest, math.hypot(positions[k, 0] - x, positions[k, 1] - y))
            highest = max(highest, positions[k, 1])
        env.min_clearance_m = min(env.min_clearance_m, nearest - sc.contact_distance)
    _score(sc, env, x, y, nearest, contact, highest)
    _observe_env(env, observation)


@njit(cache=True, nogil=True, error_model="numpy")
def control_step(records: SceneRecords, physics, arrays: SceneArrays, nstep: int, courses,
                 active) -> int:
    """One control step of the ``active`` environments of ``arrays``: each one's course (rad)
    to the autopilot and its obstacles' traffic, ``nstep`` physics substeps of ``physics``
    (`KernelPhysics`), then sensing, flags and rewards. Returns `substeps`' status. Compiled
    under numpy's error model, as ORCA's functions inlined here ask (`usv_mujoco.world.orca`)."""
    sc, pilot, traffic = records.scene[0], records.pilot[0], records.traffic[0]
    env, crowds = arrays.env, arrays.crowds
    thrusters, vessels = physics.forcing.thrusters[0], physics.forcing.slots
    qpos, qvel, ctrl = physics.data.qpos, physics.data.qvel, physics.data.ctrl
    scratch = crowd_scratch(traffic, crowds.positions.shape[1])
    for i in range(len(env)):
        if not active[i]:
            continue
        vessel, record = vessels[i], env[i]
        x, y, psi, u, v, r = _vessel_state(vessel, qpos, qvel)
        port, stbd = command(pilot, record.pilot, courses[i], sc.cruise_speed, psi, (u, v, r),
                             sc.control_timestep)
        record.course = courses[i]
        ctrl[vessel.actuator[0]] = state_command(thrusters, port)
        ctrl[vessel.actuator[1]] = state_command(thrusters, stbd)
        if sc.has_obstacles:
            move_crowd(traffic, crowds, i, sc.control_timestep, scratch[0])
            physics.obstacle_velocities[i] = crowds.velocities[i]
    status = substeps(physics, nstep, active)
    if status != STABLE:
        return status
    tracker = records.tracker[0]
    observed = np.empty(crowds.positions.shape[1:])
    for i in range(len(env)):
        if active[i]:
            _after_physics(sc, tracker, env[i], _vessel_state(vessels[i], qpos, qvel),
                           physics.contacts[i], crowds.positions[i],
                           (arrays.tracks[i], arrays.noise[i], observed),
                           arrays.observations[i])
    return status


@njit(cache=True, nogil=True)
def step_held(held: HeldArguments, nstep: int, courses, active) -> int:
    """`control_step` of a sub-batch's held arguments (`hold`), for calls from Python."""
    return control_step(held.records, held.physics, held.arrays, nstep, courses, active)


@njit(cache=True, nogil=True)
def begin_episodes(records: SceneRecords, physics, arrays: SceneArrays,
                   draws: EpisodeDraws) -> None:
    """Start episodes in environments ``draws.envs`` (whose `ENV` records are zero): the vessel
    at rest at (x, y) bow north, the goals, the obstacles at their starts with their first
    sensed positions, the currents. ``physics``: `KernelPhysics`."""
    sc, tracker = records.scene[0], records.tracker[0]
    env, observations, tracks = arrays.env, arrays.observations, arrays.tracks
    envs, x, y, goals, starts = draws.envs, draws.x, draws.y, draws.goals, draws.starts
    slots, mocap_pos, currents = physics.slots, physics.mocap_pos, physics.forcing.currents
    for j in range(len(envs)):
        i, slot, record = envs[j], slots[envs[j]], env[envs[j]]
        place_vessel(physics.forcing.slots[i], physics.data, physics.warmstart,
                     (x[j], y[j], _START_HEADING_RAD))
        if slot.goal_mocap >= 0:  # the single arena's goal marker, for rendering
            mocap_pos[slot.goal_mocap, 0] = goals[j, 0]
            mocap_pos[slot.goal_mocap, 1] = goals[j, 1]
        nearest = math.inf
        for k in range(starts.shape[1]):
            row = slot.obstacle_mocap[k]
            mocap_pos[row, 0], mocap_pos[row, 1] = starts[j, k, 0], starts[j, k, 1]
            for t in range(3):
                record.obstacle_history[k, t, 0] = draws.seen[j, k, 0]
                record.obstacle_history[k, t, 1] = draws.seen[j, k, 1]
            nearest = min(nearest, math.hypot(starts[j, k, 0] - x[j], starts[j, k, 1] - y[j]))
        currents[i, 0], currents[i, 1] = draws.waters[j, 0], draws.waters[j, 1]
        physics.obstacle_velocities[i] = 0.0
        physics.contacts[i] = False
        if tracker.kalman:
            start_tracks(tracker, tracks[i], draws.seen[j])
        record.course = record.heading = _START_HEADING_RAD
        for t in range(3):
            record.own_history[t, 0], record.own_history[t, 1] = x[j], y[j]
        record.goal[0], record.goal[1] = goals[j, 0], goals[j, 1]
        record.previous_y = y[j]
        record.previous_goal_distance = goal_distance(x[j], y[j], goals[j, 0], goals[j, 1])
        record.time_to_goal_s = math.nan
        record.case = NO_CASE
        record.min_clearance_m = (nearest - sc.hull_radius - _OBSTACLE_RADIUS_M
                                  if sc.has_obstacles else math.inf)
        _observe_env(record, observations[i])


@njit(cache=True, nogil=True)
def begin_held(held: HeldArguments, draws: EpisodeDraws, routes: RouteArrays) -> None:
    """`begin_episodes` of a sub-batch's held arguments (`hold`), the obstacles' paths laid
    first (`start_crowds`, their routes from ``routes``), for calls from Python."""
    if held.records.scene[0].has_obstacles:
        start_crowds(held.arrays.crowds, draws.envs, draws.starts, draws.ends, draws.routes,
                     routes)
    begin_episodes(held.records, held.physics, held.arrays, draws)


class _Drawn(NamedTuple):
    """New episodes of one part, drawn (`SceneCore._draw_episodes`), not yet begun."""

    draws: EpisodeDraws
    """Their scenes (``envs`` numbered in the whole batch)."""
    weathers: list | None
    """Each episode's wind and sea (`draw_weather`); None in calm weather."""


class SceneCore:
    """Draws, steps and scores one scene in E environments."""

    def __init__(self, spec: SceneSpec, vessel: VesselParams, envs: int, *,
                 surroundings: Surroundings, sensor_noise_std: float, tracker: str,
                 terminate_on_collision: bool) -> None:
        self.spec, self.vessel, self.envs = spec, vessel, envs
        self.wind, self.sea = surroundings.wind, surroundings.sea
        self.terminate_on_collision = terminate_on_collision
        self.sensor = ObstacleSensor(sensor_noise_std, tracker, constants.CONTROL_TIMESTEP_S, envs,
                                     N_OBSTACLES)
        self.traffic = ObstacleTraffic(TRAFFIC, envs, N_OBSTACLES)
        self.state = np.zeros(envs, ENV)
        """Each environment's `ENV` record."""
        self.state["course"] = constants.USV_START_HEADING_RAD
        self.state["case"] = NO_CASE
        self.observations = np.zeros(envs, OBSERVATION)
        """Each environment's latest observation, every entry (`OBSERVATION`)."""
        self._weathers = [CALM] * envs
        """Each environment's `EpisodeWeather`, as its last reset drew it."""
        self._records = SceneRecords(scene_record(spec, vessel, terminate_on_collision),
                                     pilot_record(vessel), self.traffic.record,
                                     self.sensor.record)
        self._kernels: dict[tuple[object, int], Specialized] = {}
        """Each kernel's `Specialized` call for each part of the physics."""
        self._views: dict[tuple[int, int], SceneArrays] = {}
        """`arrays` of each part."""
        self._held: dict[int, tuple[object, HeldArguments]] = {}
        """Each part's `hold` of its kernel arguments, with the physics' arguments held."""
        self._bytes: np.ndarray | None = None
        """`_state_bytes`."""
        self._entries: dict[int | None, list[tuple[str, np.ndarray]]] = {}
        """Each observation entry's view of `observations` (key None) or of one row of it."""
        self.scenes = SceneDraws(spec, surroundings.max_random_current,
                                 surroundings.fixed_current)
        """Draws new episodes' scenes."""
        announce_compilation(control_step)

    def __getstate__(self) -> dict:
        # The kept views would copy into arrays of their own, apart from the copied state.
        return {**self.__dict__, "_views": {}, "_kernels": {}, "_entries": {},
                "_held": {}, "_bytes": None}

    # -- what other layers read (views into `state`) --------------------------------------------
    @property
    def flags(self) -> dict[str, np.ndarray]:
        """The episodes' `EpisodeFlags` fields, arrays (E,)."""
        return {name: self.state[name] for name in FLAGS}

    @property
    def terms(self) -> np.ndarray:
        """Each reward case's value on the last step (E, 4), 0 where it did not apply."""
        return self.state["terms"]

    @property
    def reward(self) -> np.ndarray:
        """The last step's reward (E,)."""
        return self.state["reward"]

    @property
    def terminal(self) -> np.ndarray:
        """Whether the last step ended the episode (E,)."""
        return self.state["terminal"]

    @property
    def courses(self) -> np.ndarray:
        """Course (rad) commanded at the last step (E,)."""
        return self.state["course"]

    @property
    def goals(self) -> np.ndarray:
        """Goal centres (E, 2) (m)."""
        return self.state["goal"]

    def episode_weather(self, env: int) -> EpisodeWeather:
        """The wind and sea realization environment ``env``'s present episode drew at its
        reset (from its random state, after the scene): what its physics blows and waves
        with, for readers such as replays, which must not draw it again."""
        return self._weathers[env]

    @property
    def own_history(self) -> np.ndarray:
        """Own (x, y) at t-2, t-1, t (E, 3, 2)."""
        return self.state["own_history"]

    # -- episodes ------------------------------------------------------------------------------
    def reset(self, envs: Sequence[int], randoms: Sequence[np.random.RandomState],
              physics: Sequence[Part]) -> None:
        """Start new episodes in ``envs``, each drawn from its own random state
        (``randoms[i]``, one per environment); ``physics``: the `parts` of the E environments'
        physics."""
        mine = by_part(np.asarray(envs, dtype=np.int64), physics)
        for k, part in enumerate(physics):
            self._restart(k, part, mine[k], randoms)

    def _restart(self, k: int, part: Part, envs: np.ndarray, randoms: Sequence) -> None:
        """New episodes in ``envs`` (none: nothing) of part ``k``, drawn and begun."""
        if len(envs):
            self._begin(k, part, self._draw_episodes(envs, part, randoms))

    def _draw_episodes(self, envs: np.ndarray, part: Part, randoms: Sequence) -> _Drawn:
        """New episodes' scenes for ``envs`` (all of ``part``), their obstacles' routes and
        first sensed positions: the Python half of starting them."""
        x, y, goals, starts, ends, waters = self.scenes.draw([randoms[i] for i in envs])
        weathers = None
        if self.wind is not None or self.sea is not None:
            drawn = [draw_weather(self.wind, self.sea, self.vessel.draft, randoms[i])
                     for i in envs]
            for env, (weather, _) in zip(envs.tolist(), drawn, strict=True):
                self._weathers[env] = weather
            weathers = [rows for _, rows in drawn]
        routes = (self.traffic.plan(starts, ends) if self.spec.has_obstacles
                  else np.zeros(starts.shape[:2], np.int64))
        seen = self.sensor.measure_first(starts, [randoms[i] for i in envs])
        return _Drawn(EpisodeDraws(envs - part.first, x, y, goals, starts, ends, routes, waters,
                                   seen), weathers)

    def _begin(self, k: int, part: Part, drawn: _Drawn) -> None:
        """Start the episodes ``drawn`` in part ``k``: their records zeroed, their weather,
        then the compiled `begin_held`."""
        draws = drawn.draws
        self._state_bytes()[draws.envs + part.first] = 0
        if drawn.weathers is not None:
            part.physics.set_weather(draws.envs, drawn.weathers)
        self._kernel(begin_held, k)(self._held_arguments(k, part), draws,
                                    self.traffic.routes.arrays())

    def _state_bytes(self) -> np.ndarray:
        """`state` as bytes (E, record size), kept: zeroing records through it is cheaper than
        assigning a zero record to them."""
        if self._bytes is None:
            self._bytes = self.state.view(np.uint8).reshape(self.envs, ENV.itemsize)
        return self._bytes

    def arrays(self, start: int, stop: int) -> SceneArrays:
        """The kernels' views of environments ``start`` .. ``stop - 1`` (kept between calls:
        slicing records costs microseconds)."""
        views = self._views.get((start, stop))
        if views is None:
            part = slice(start, stop)
            views = SceneArrays(self.state[part], self.observations[part],
                                self.sensor.tracks[part], self.sensor.noise[part],
                                CrowdArrays(*(array[part] for array in self.traffic.arrays())))
            self._views[(start, stop)] = views
        return views

    def _kernel(self, kernel, part: int) -> Specialized:
        key = (kernel, part)
        if key not in self._kernels:
            self._kernels[key] = Specialized(kernel)
        return self._kernels[key]

    # -- stepping ------------------------------------------------------------------------------
    def step(self, courses: np.ndarray, physics: Sequence[Part], nstep: int,
             randoms: Sequence, active: np.ndarray, crew: Crew | None = None,
             begin: np.ndarray | None = None) -> None:
        """Start new episodes in ``begin`` (environments not ``active``; None: none), then one
        control step of the ``active`` (E,) environments towards ``courses`` (E,) (rad):
        autopilot, traffic, ``nstep`` physics substeps, sensing and scoring (none when
        episodes begin and no environment is active). ``physics``: the `parts` of the
        environments' physics. With a ``crew``, parts 1 .. T - 1 step on its threads, handed
        over last part first, part 0 here; a handed part's new episodes are drawn while it
        steps and begun once it is done: they do not step (`substeps` leaves an environment
        that does not step as it was), so beginning them after the step gives the same bits
        as before it. Raises `dm_control.rl.control.PhysicsError` naming an environment whose
        state became invalid.
        """
        stepping = begin is None or np.count_nonzero(active) > 0
        statuses, handed, drawn = [STABLE] * len(physics), [], {}
        mine = None if begin is None else by_part(begin, physics)
        try:
            for k in reversed(range(len(physics))):
                part = physics[k]
                if crew is None or k == 0 or not stepping:
                    if mine is not None:
                        self._restart(k, part, mine[k], randoms)
                    if stepping:
                        statuses[k] = self._step_part(k, part, courses, nstep, randoms, active)
                    continue
                self.sensor.draw_noise(randoms, active, range(part.first, part.stop))
                crew.start(k, self._held_arguments(k, part), nstep,
                           courses[part.first:part.stop], active[part.first:part.stop])
                handed.append(k)
                if mine is not None and len(mine[k]):
                    drawn[k] = self._draw_episodes(mine[k], part, randoms)
        finally:
            for j in handed:
                statuses[j] = crew.finish(j)
        for k, episodes in drawn.items():
            self._begin(k, physics[k], episodes)
        for (_, first, _), status in zip(physics, statuses, strict=True):
            if status != STABLE:
                raise_unstable(status if status == UNSTABLE else first + status)

    def _step_part(self, k: int, part: Part, courses: np.ndarray, nstep: int,
                   randoms: Sequence, active: np.ndarray) -> int:
        """Part ``k``'s control step on this thread: its sensor noise, its kernel."""
        self.sensor.draw_noise(randoms, active, range(part.first, part.stop))
        _, first, stop = part
        return self._kernel(step_held, k)(self._held_arguments(k, part), int(nstep),
                                          courses[first:stop], active[first:stop])

    def _held_arguments(self, k: int, part: Part) -> HeldArguments:
        """Part ``k``'s kernel arguments, held (`hold`) until its physics' arguments change
        (MuJoCo's data replaced, a new episode's weather widened its rows)."""
        physics = part.physics.kernel_arguments()
        kept = self._held.get(k)
        if kept is None or kept[0] is not physics:
            kept = (physics, hold(self._records, physics, self.arrays(part.first, part.stop)))
            self._held[k] = kept
        return kept[1]

    def obstacle_positions(self) -> np.ndarray:
        """True obstacle positions (E, 3, 2) (m)."""
        if not self.spec.has_obstacles:
            return np.broadcast_to(np.asarray(constants.OBSTACLE_PARKING_M), (self.envs, 3, 2))
        return self.traffic.positions

    # -- reading -------------------------------------------------------------------------------
    def observation(self, envs: np.ndarray | None = None) -> collections.OrderedDict:
        """The scene's observation entries of environments ``envs`` (default all), each with a
        leading axis, clipped to its spec."""
        if envs is None:
            return collections.OrderedDict([(key, view.copy()) for key, view in self._views_of()])
        rows = self.observations[envs]
        return collections.OrderedDict((key, rows[key].copy()) for key in self.spec.observations)

    def observation_of(self, env: int) -> collections.OrderedDict:
        """Environment ``env``'s observation entries, without the batch axis (a single
        environment's)."""
        return collections.OrderedDict([(key, view.copy()) for key, view in self._views_of(env)])

    def _views_of(self, env: int | None = None) -> list[tuple[str, np.ndarray]]:
        """The observation entries' views of `observations` (``env`` None) or of its row
        ``env``, kept: taking a field of a record array costs more than copying it."""
        if env not in self._entries:
            rows = self.observations if env is None else self.observations[env:env + 1]
            self._entries[env] = [(key, rows[key] if env is None else rows[key][0, ...])
                                  for key in self.spec.observations]
        return self._entries[env]

    def episode_flags(self, env: int) -> EpisodeFlags:
        """Environment ``env``'s `EpisodeFlags`."""
        record = self.state[env]
        return EpisodeFlags(self.spec.name, **{name: record[name].item() for name in FLAGS})

    def reward_terms(self, env: int) -> dict[str, float]:
        """Environment ``env``'s last reward by the case that applied."""
        record = self.state[env]
        case = int(record["case"])
        return {} if case < 0 else {TERMS[case]: float(record["terms"][case])}
