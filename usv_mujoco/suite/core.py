"""`SceneCore`: the task logic of one scene for E environments at once, in numpy arrays.

One implementation for the single environment (E = 1, the dm_control `USVTask`) and for a
batch (`BatchEnvironment`): the scene draws, the autopilot, the obstacle traffic, sensing,
the episode's flags, rewards and observations are computed for every environment together,
and environment i's numbers do not depend on the others. Each environment draws from its own
``numpy.random.RandomState``, in the same order as a single environment would.

The physics is the caller's (`usv_mujoco.suite.physics`): an object with

- ``vessel_state() -> (x, y, psi, u, v, r)``, arrays (E,), body origin, body frame;
- ``place_vessels(envs, x, y, psi)``: at rest, thrusters off;
- ``command_thrust(port, starboard)``: arrays (E,) (N);
- ``set_currents(envs, currents)``, ``place_goals(envs, centres)``,
  ``place_obstacles(envs, positions)``;
- ``obstacle_velocities`` (E, 3, 2), which it glides the obstacles at during the next step,
  and ``contact_in_last_step`` (E,), whether MuJoCo saw a hull-obstacle contact in it.

Masks: ``active`` (E,) marks the environments that step; the others (just reset, or left out
of the step) stay exactly as they are: no noise drawn, autopilot and tracks kept.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from usv_mujoco.suite import scene
from usv_mujoco.suite.observations import assemble
from usv_mujoco.suite.outcomes import EpisodeFlags
from usv_mujoco.suite.scenes import PASS_OBSTACLES, SceneSpec
from usv_mujoco.vessel.autopilot import Autopilot
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.world.sensing import ObstacleSensor
from usv_mujoco.world.traffic import ObstacleTraffic, TrafficConfig

TRAFFIC = TrafficConfig(
    radius_m=scene.OBSTACLE_RADIUS_M,
    cruise_speed_m_s=scene.OBSTACLE_MAX_SPEED_M_S,
    arena_half_size_m=scene.ARENA_HALF_SIZE_M,
    grid_resolution_m=scene.ASTAR_GRID_RESOLUTION_M,
    lookahead_m=scene.PATH_LOOKAHEAD_M,
    orca_time_horizon_s=scene.OBSTACLE_ORCA_TIME_HORIZON_S,
    orca_neighbor_dist_m=scene.OBSTACLE_ORCA_NEIGHBOR_DIST_M,
    orca_safety_margin_m=scene.OBSTACLE_ORCA_SAFETY_MARGIN_M,
)
"""How the scenes' obstacles plan, move and avoid each other."""

TERMS = ("collision", "success", "near_miss", "progress")
"""The reward's cases, in the order they take precedence."""
N_OBSTACLES = len(scene.OBSTACLE_START_CENTRES_M)
_FLAG_ARRAYS = {"collided": bool, "left_arena": bool, "goal_reached": bool,
                "obstacles_passed": bool, "path_length_m": float, "steps": np.int64,
                "time_s": float, "time_to_goal_s": float, "min_clearance_m": float}


def goal_distance(own: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Distance (E,) from each vessel's centre (E, 2) to its goal rectangle (0 inside it), m."""
    gap = np.abs(own - goals) - 0.5 * np.asarray(scene.GOAL_SIZE_M)
    return np.hypot(np.maximum(gap[:, 0], 0.0), np.maximum(gap[:, 1], 0.0))


def _put(target: np.ndarray, values, active: np.ndarray | None) -> None:
    """``target[...] = values`` in the ``active`` (E,) environments (all: None)."""
    if active is None:
        target[...] = values
    else:
        np.copyto(target, values, where=active.reshape(-1, *([1] * (target.ndim - 1))))


def _shift_in(history: np.ndarray, latest: np.ndarray, axis: int,
              active: np.ndarray | None) -> None:
    """Drop the oldest entry of ``history`` along ``axis`` and append ``latest`` there."""
    shifted = np.concatenate([history.take(range(1, history.shape[axis]), axis=axis),
                              np.expand_dims(latest, axis)], axis=axis)
    _put(history, shifted, active)


class SceneCore:
    """Draws, steps and scores one scene in E environments."""

    def __init__(self, spec: SceneSpec, vessel: VesselParams, envs: int, *,
                 fixed_current: tuple[float, float] | None, max_random_current: float,
                 sensor_noise_std: float, tracker: str, terminate_on_collision: bool) -> None:
        self.spec, self.vessel, self.envs = spec, vessel, envs
        self.fixed_current = fixed_current
        self.max_random_current = max_random_current
        self.terminate_on_collision = terminate_on_collision
        self.sensor = ObstacleSensor(sensor_noise_std, tracker, scene.CONTROL_TIMESTEP_S, envs,
                                     N_OBSTACLES)
        self.autopilot = Autopilot(vessel, envs=envs)
        self.traffic = ObstacleTraffic(TRAFFIC, envs, N_OBSTACLES) if spec.has_obstacles else None
        self._contact_distance = vessel.hull_radius + scene.OBSTACLE_RADIUS_M
        self.own_history = np.zeros((envs, 3, 2))
        """Own (x, y) at t-2, t-1, t (E, 3, 2)."""
        self.obstacle_history = np.zeros((envs, N_OBSTACLES, 3, 2))
        """Sensed obstacle (x, y) at t-2, t-1, t (E, 3, 3, 2)."""
        self.goals = np.zeros((envs, 2))
        self.heading = np.zeros(envs)
        self.body_velocity = np.zeros((envs, 3))
        self.flags = {name: np.zeros(envs, dtype) for name, dtype in _FLAG_ARRAYS.items()}
        """The episodes' `EpisodeFlags` fields, arrays (E,)."""
        self.terms = np.zeros((envs, len(TERMS)))
        """Each reward case's value on the last step (E, 4), 0 where it did not apply."""
        self.applied = np.zeros((envs, len(TERMS)), dtype=bool)
        """Which cases applied on the last step (E, 4)."""
        self.reward = np.zeros(envs)
        self.terminal = np.zeros(envs, dtype=bool)
        self.courses = np.full(envs, scene.USV_START_HEADING_RAD)
        """Course (rad) commanded at the last step (E,)."""
        self._previous_y = np.zeros(envs)
        self._previous_goal_distance = np.zeros(envs)
        self._in_contact = np.zeros(envs, dtype=bool)
        self._every = np.ones(envs, dtype=bool)
        self._no_obstacle = np.full(envs, math.inf)
        rewards = spec.rewards
        self._constant_terms = np.tile([rewards.collision, rewards.success, rewards.near_miss,
                                        0.0], (envs, 1))

    # -- episodes ------------------------------------------------------------------------------
    def reset(self, envs: Sequence[int], randoms: Sequence[np.random.RandomState],
              physics) -> None:
        """Start new episodes in ``envs``, each drawn from its own random state."""
        envs = np.asarray(envs, dtype=np.int64)
        draws = [self._draw(random) for random in randoms]
        x, y, goals, starts, ends, currents = (np.array(col) for col in zip(*draws, strict=True))
        physics.place_vessels(envs, x, y, np.full(len(envs), scene.USV_START_HEADING_RAD))
        physics.place_goals(envs, goals)
        physics.place_obstacles(envs, starts)
        physics.set_currents(envs, currents)
        if self.traffic is not None:
            self.traffic.reset(envs, starts, ends)
        self.autopilot.reset(envs)
        own = np.stack([x, y], axis=1)
        self.own_history[envs] = own[:, None]
        seen = self.sensor.reset(envs, starts, randoms)
        self.obstacle_history[envs] = seen[:, :, None]
        self.goals[envs] = goals
        self.heading[envs] = scene.USV_START_HEADING_RAD
        self.body_velocity[envs] = 0.0
        self._previous_y[envs] = y
        self._previous_goal_distance[envs] = goal_distance(own, goals)
        self._in_contact[envs] = False
        for name, values in self.flags.items():
            values[envs] = math.nan if name == "time_to_goal_s" else 0
        clearance = np.full(len(envs), math.inf)
        if self.spec.has_obstacles:
            nearest = np.hypot(*np.moveaxis(starts - own[:, None], -1, 0)).min(axis=1)
            clearance = nearest - self.vessel.hull_radius - scene.OBSTACLE_RADIUS_M
        self.flags["min_clearance_m"][envs] = clearance
        self.terms[envs], self.applied[envs] = 0.0, False
        self.reward[envs], self.terminal[envs] = 0.0, False
        self.courses[envs] = scene.USV_START_HEADING_RAD

    def _draw(self, random: np.random.RandomState):
        """One episode's scene, drawn in the single environment's order."""
        spec = self.spec
        x = random.uniform(*spec.start_x_m)
        start_y = spec.start_y_m
        y = start_y if isinstance(start_y, float) else random.uniform(*start_y)
        goal = ((random.uniform(*scene.GOAL_CENTRE_X_M), scene.GOAL_CENTRE_Y_M)
                if spec.has_goal else (0.0, 100.0))
        if spec.has_obstacles:
            half = 0.5 * scene.OBSTACLE_SQUARE_SIDE_M
            starts = np.asarray(scene.OBSTACLE_START_CENTRES_M) + random.uniform(-half, half,
                                                                                 (3, 2))
            ends = np.asarray(scene.OBSTACLE_END_CENTRES_M) + random.uniform(-half, half, (3, 2))
        else:
            starts = ends = np.asarray(scene.OBSTACLE_PARKING_M)
        if self.max_random_current > 0:
            speed = random.uniform(0.0, self.max_random_current)
            angle = random.uniform(-math.pi, math.pi)
            current = (speed * math.cos(angle), speed * math.sin(angle))
        else:
            current = self.fixed_current or (0.0, 0.0)
        return x, y, goal, starts, ends, current

    # -- stepping ------------------------------------------------------------------------------
    def before_step(self, courses: np.ndarray, physics, active: np.ndarray | None = None) -> None:
        """Command the courses (E,) (rad) at cruise speed and move the obstacle traffic."""
        _, _, psi, u, v, r = physics.vessel_state()
        port, starboard = self.autopilot.command(courses, scene.CRUISE_SPEED_M_S, psi, (u, v, r),
                                                 scene.CONTROL_TIMESTEP_S, active)
        if active is not None:
            courses = np.where(active, courses, self.courses)
        self.courses = np.asarray(courses, dtype=float)
        physics.command_thrust(port, starboard)
        if self.traffic is not None:
            velocities = self.traffic.step(scene.CONTROL_TIMESTEP_S, active)
            if active is not None:
                velocities = np.where(active[:, None, None], velocities, 0.0)
            physics.obstacle_velocities = velocities.copy()

    def obstacle_positions(self) -> np.ndarray:
        """True obstacle positions (E, 3, 2) (m)."""
        if self.traffic is None:
            return np.broadcast_to(np.asarray(scene.OBSTACLE_PARKING_M), (self.envs, 3, 2))
        return self.traffic.positions

    def after_step(self, physics, randoms: Sequence, active: np.ndarray | None = None) -> None:
        """Update the episodes' flags, rewards and observations after the physics step."""
        x, y, psi, u, v, r = physics.vessel_state()
        own = np.stack([x, y], axis=1)
        flags = self.flags
        step = own - self.own_history[:, -1]
        _put(flags["path_length_m"], flags["path_length_m"] + np.hypot(step[:, 0], step[:, 1]),
             active)
        flags["steps"] += 1 if active is None else active
        np.multiply(flags["steps"], scene.CONTROL_TIMESTEP_S, out=flags["time_s"])
        _shift_in(self.own_history, own, 1, active)
        _put(self.heading, psi, active)
        _put(self.body_velocity, np.stack([u, v, r], axis=1), active)
        nearest = self._no_obstacle
        if self.spec.has_obstacles:
            obstacles = self.obstacle_positions()
            _shift_in(self.obstacle_history, self.sensor.observe(obstacles, randoms, active), 2,
                      active)
            gap = obstacles - own[:, None]
            nearest = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)
            _put(flags["min_clearance_m"],
                 np.minimum(flags["min_clearance_m"], nearest - self._contact_distance), active)
        self._score(physics, own, nearest, active)

    def _score(self, physics, own: np.ndarray, nearest: np.ndarray,
               active: np.ndarray | None) -> None:
        """The step's reward by case (the first case that applies) and whether it ends."""
        spec, rewards, flags = self.spec, self.spec.rewards, self.flags
        mask = self._every if active is None else active
        touching = (nearest <= self._contact_distance) | physics.contact_in_last_step
        if not spec.has_obstacles:
            touching[:] = False
        new_contact = touching > self._in_contact
        _put(self._in_contact, touching, active)
        left = (np.abs(own) > scene.ARENA_HALF_SIZE_M).any(axis=1)
        collision = mask & (left | new_contact)
        terminal = left | (new_contact & self.terminate_on_collision)
        flags["left_arena"] |= mask & left
        flags["collided"] |= collision
        distance = goal_distance(own, self.goals)
        reached = (mask > flags["goal_reached"]) & (distance <= self.vessel.hull_radius)
        if not spec.has_goal:
            reached[:] = False
        flags["goal_reached"] |= reached
        np.copyto(flags["time_to_goal_s"], flags["time_s"], where=reached)
        if spec.has_obstacles:
            passing = mask > (flags["obstacles_passed"] | flags["collided"])
            ahead = own[:, 1] > self.obstacle_positions()[:, :, 1].max(axis=1)
            flags["obstacles_passed"] |= passing & ahead
        objective = (flags["obstacles_passed"] if spec.objective == PASS_OBSTACLES
                     else flags["goal_reached"])
        success = objective > collision
        near_miss = (nearest > self._contact_distance) & (
            nearest < self._contact_distance + scene.NEAR_MISS_MARGIN_M)
        near_miss &= ~(collision | success)
        progress = ~(collision | success | near_miss)
        if spec.objective == PASS_OBSTACLES:
            gain = rewards.progress_gain * (own[:, 1] - self._previous_y) - rewards.step_cost
        else:
            gain = rewards.progress_gain * (self._previous_goal_distance - distance)
            gain -= rewards.step_cost
        applied = np.stack([collision, success, near_miss, progress], axis=1)
        terms = self._constant_terms.copy()
        terms[:, 3] = gain
        terms *= applied
        _put(self.applied, applied, active)
        _put(self.terms, terms, active)
        _put(self.reward, terms.sum(axis=1), active)
        _put(self.terminal, terminal | success, active)
        _put(self._previous_y, own[:, 1], active)
        _put(self._previous_goal_distance, distance, active)

    # -- reading -------------------------------------------------------------------------------
    def observation(self) -> dict[str, np.ndarray]:
        """The scene's observation entries, each with a leading E axis, clipped to its spec."""
        return assemble(self.spec.observations, self.own_history, self.heading,
                        self.body_velocity, self.obstacle_history, self.goals)

    def episode_flags(self, env: int) -> EpisodeFlags:
        """Environment ``env``'s `EpisodeFlags`."""
        values = {name: array[env].item() for name, array in self.flags.items()}
        return EpisodeFlags(self.spec.name, **values)

    def reward_terms(self, env: int) -> dict[str, float]:
        """Environment ``env``'s last reward by the case that applied."""
        return {name: float(self.terms[env, k]) for k, name in enumerate(TERMS)
                if self.applied[env, k]}
