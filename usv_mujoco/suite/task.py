"""`USVTask`: one scene (a `SceneSpec`) for a vessel with inertia, driven through the autopilot.

The hooks follow dm_control's `base.Task`: `initialize_episode` draws the scene from
``self.random`` (vessel start, goal, obstacle routes, current, sensor noise), `before_step`
turns the action into an autopilot command and moves the obstacle traffic, `after_step` updates
the episode's flags and reward, and `get_observation` reads the scene's entries. The scene's
constants live in `usv_mujoco.suite.scene`, its description in `usv_mujoco.suite.scenes`.
"""

from __future__ import annotations

import collections
import math
import numbers

import numpy as np
from dm_control.suite import base
from dm_env import specs

from usv_mujoco.suite import scene
from usv_mujoco.suite.observations import observation_spec, read_entries
from usv_mujoco.suite.outcomes import EpisodeFlags
from usv_mujoco.suite.physics import Physics
from usv_mujoco.suite.scenes import PASS_OBSTACLES, scene_spec
from usv_mujoco.vessel.autopilot import Autopilot
from usv_mujoco.vessel.coupling import as_current
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.world.sensing import ObstacleSensor
from usv_mujoco.world.traffic import ObstacleTraffic, TrafficConfig

ACTION_MODES = ("discrete", "course")
"""``discrete``: one of the five course indices (the paper's action space); ``course``: any
course over ground in radians, for planners that command the autopilot directly."""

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


class USVTask(base.Task):
    """One of the paper's scenes for a vessel with inertia, driven through the autopilot."""

    def __init__(
        self,
        scene_name: str,
        vessel: VesselParams,
        current=None,
        max_random_current: float = 0.0,
        sensor_noise_std: float = 0.0,
        tracker: str = "none",
        terminate_on_collision: bool = True,
        action_mode: str = "discrete",
        random=None,
    ) -> None:
        self.spec = scene_spec(scene_name)
        max_random_current = float(max_random_current)
        if not (math.isfinite(max_random_current) and max_random_current >= 0):
            raise ValueError(f"max_random_current must be >= 0 (m/s), got {max_random_current}")
        if current is not None and max_random_current > 0:
            raise ValueError("give either a fixed current or max_random_current, not both")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"unknown action_mode {action_mode!r}; valid: {list(ACTION_MODES)}")
        self.scene = scene_name
        self.vessel = vessel
        self.fixed_current = None if current is None else as_current(current)
        self.max_random_current = max_random_current
        self.terminate_on_collision = bool(terminate_on_collision)
        self.action_mode = action_mode
        self.sensor = ObstacleSensor(float(sensor_noise_std), tracker, scene.CONTROL_TIMESTEP_S)
        self.autopilot = Autopilot(vessel)
        self.has_obstacles = self.spec.has_obstacles
        self.has_goal = self.spec.has_goal
        self.traffic: ObstacleTraffic | None = None
        self.flags = EpisodeFlags(scene_name)
        self.reward_terms: dict[str, float] = {}
        self.last_course_rad = scene.USV_START_HEADING_RAD
        """Course (rad) commanded at the last step."""
        super().__init__(random=random)

    # -- episode set-up ------------------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        rng = self.random
        x = rng.uniform(*self.spec.start_x_m)
        start_y = self.spec.start_y_m
        y = start_y if isinstance(start_y, float) else rng.uniform(*start_y)
        physics.set_usv_pose(x, y, scene.USV_START_HEADING_RAD)
        physics.data.act[:] = 0.0
        physics.data.ctrl[:] = 0.0

        goal_x = rng.uniform(*scene.GOAL_CENTRE_X_M) if self.has_goal else 0.0
        goal_y = scene.GOAL_CENTRE_Y_M if self.has_goal else 100.0
        physics.set_goal_position(np.array([goal_x, goal_y]))
        self._draw_traffic(physics, rng)
        self._draw_current(physics, rng)
        self.autopilot.reset()

        own = physics.usv_position()
        self._own_history = collections.deque([own] * 3, maxlen=3)
        seen = self.sensor.reset(physics.obstacle_positions(), rng)
        self._obstacle_history = collections.deque([seen] * 3, maxlen=3)
        self._previous_y = own[1]
        self._previous_goal_distance = physics.usv_to_goal()
        self._in_contact = False
        self.flags = EpisodeFlags(self.scene)
        if self.has_obstacles:
            gap = physics.obstacle_distances().min() - self.vessel.hull_radius
            self.flags.min_clearance_m = float(gap - scene.OBSTACLE_RADIUS_M)
        self.reward_terms = {}
        self._reward = 0.0
        self._terminal = False
        self.last_course_rad = scene.USV_START_HEADING_RAD

    def _draw_traffic(self, physics: Physics, rng: np.random.RandomState) -> None:
        if self.has_obstacles:
            half = 0.5 * scene.OBSTACLE_SQUARE_SIDE_M
            starts = np.asarray(scene.OBSTACLE_START_CENTRES_M) + rng.uniform(-half, half, (3, 2))
            ends = np.asarray(scene.OBSTACLE_END_CENTRES_M) + rng.uniform(-half, half, (3, 2))
            self.traffic = ObstacleTraffic(TRAFFIC, starts, ends)
        else:
            starts = np.asarray(scene.OBSTACLE_PARKING_M)
            self.traffic = None
        physics.set_obstacle_positions(starts)
        physics.obstacle_velocities = np.zeros((3, 2))

    def _draw_current(self, physics: Physics, rng: np.random.RandomState) -> None:
        if self.max_random_current > 0:
            speed = rng.uniform(0.0, self.max_random_current)
            angle = rng.uniform(-math.pi, math.pi)
            physics.set_current((speed * math.cos(angle), speed * math.sin(angle)))
        else:
            physics.set_current(self.fixed_current or (0.0, 0.0))

    # -- stepping ------------------------------------------------------------------------------
    def before_step(self, action, physics: Physics) -> None:
        if self.action_mode == "course":
            course = validate_course(action)
        else:
            course = scene.ACTION_COURSES_RAD[validate_action(action)]
        self.last_course_rad = course
        self.set_course(course, physics)

    def set_course(self, course_rad: float, physics: Physics) -> None:
        """Command a course (rad) at cruise speed and move the obstacles for one control step."""
        dynamics = physics.dynamics
        _, _, psi = dynamics.pose()
        thrust = self.autopilot.command(
            course_rad, scene.CRUISE_SPEED_M_S, psi, dynamics.body_velocity(),
            scene.CONTROL_TIMESTEP_S,
        )
        dynamics.command_thrust(*thrust)
        if self.traffic is not None:
            physics.obstacle_velocities = self.traffic.step(scene.CONTROL_TIMESTEP_S).copy()

    def after_step(self, physics: Physics) -> None:
        own = physics.usv_position()
        self._update_path(own)
        nearest = self._sense_obstacles(physics, own)
        terms, terminal = self._reward_terms(physics, own, nearest)
        self.reward_terms = terms
        self._reward = float(sum(terms.values()))
        self._terminal = terminal

    def _update_path(self, own: np.ndarray) -> None:
        flags = self.flags
        last = self._own_history[-1]
        flags.path_length_m += math.hypot(own[0] - last[0], own[1] - last[1])
        flags.steps += 1
        flags.time_s = flags.steps * scene.CONTROL_TIMESTEP_S
        self._own_history.append(own)

    def _sense_obstacles(self, physics: Physics, own: np.ndarray) -> float:
        """Observe the obstacles; returns the centre distance to the nearest (inf if none)."""
        if not self.has_obstacles:
            return math.inf
        obstacles = physics.obstacle_positions()
        self._obstacle_history.append(self.sensor.observe(obstacles, self.random))
        nearest = min(math.hypot(dx, dy) for dx, dy in (obstacles - own).tolist())
        contact_distance = self.vessel.hull_radius + scene.OBSTACLE_RADIUS_M
        self.flags.min_clearance_m = min(self.flags.min_clearance_m, nearest - contact_distance)
        return nearest

    def _reward_terms(
        self, physics: Physics, own: np.ndarray, nearest: float
    ) -> tuple[dict[str, float], bool]:
        """The step's reward by case (the first case that applies) and whether it ends."""
        flags, rewards = self.flags, self.spec.rewards
        contact_distance = self.vessel.hull_radius + scene.OBSTACLE_RADIUS_M
        terms: dict[str, float] = {}
        terminal = False
        touching = self.has_obstacles and (
            nearest <= contact_distance or physics.contact_in_last_step
        )
        new_contact = touching and not self._in_contact
        self._in_contact = touching
        if bool(np.any(np.abs(own) > scene.ARENA_HALF_SIZE_M)):
            flags.left_arena = flags.collided = True
            terms["collision"] = rewards.collision
            terminal = True
        elif new_contact:
            flags.collided = True
            terms["collision"] = rewards.collision
            terminal = self.terminate_on_collision

        goal_distance = physics.usv_to_goal()
        if self.has_goal and not flags.goal_reached and goal_distance <= self.vessel.hull_radius:
            flags.goal_reached = True
            flags.time_to_goal_s = flags.time_s
        if self.has_obstacles and not flags.obstacles_passed and not flags.collided:
            flags.obstacles_passed = bool(own[1] > physics.obstacle_positions()[:, 1].max())

        if "collision" not in terms:
            if flags.objective_met:
                terms["success"] = rewards.success
                terminal = True
            elif self.has_obstacles and contact_distance < nearest < (
                contact_distance + scene.NEAR_MISS_MARGIN_M
            ):
                terms["near_miss"] = rewards.near_miss
            elif self.spec.objective == PASS_OBSTACLES:
                terms["progress"] = rewards.progress_gain * (own[1] - self._previous_y)
                terms["progress"] -= rewards.step_cost
            else:
                terms["progress"] = rewards.progress_gain * (
                    self._previous_goal_distance - goal_distance
                ) - rewards.step_cost
        self._previous_y = own[1]
        self._previous_goal_distance = goal_distance
        return terms, terminal

    def get_reward(self, physics: Physics) -> float:
        return self._reward

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self._terminal else None

    # -- specs and observations ----------------------------------------------------------------
    def observation_spec(self, physics: Physics) -> collections.OrderedDict:
        return observation_spec(self.spec.observations)

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        if self.action_mode == "course":
            return specs.BoundedArray((), np.float64, -math.pi, math.pi, name="course_rad")
        return specs.DiscreteArray(len(scene.ACTION_COURSES_RAD), dtype=np.int64, name="course")

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        return read_entries(
            self.spec.observations, self._own_history, physics.usv_heading(),
            physics.usv_body_velocity(), self._obstacle_history, physics.goal_position(),
        )


def validate_action(action) -> int:
    """The action as an int in [0, 5); anything else raises ValueError naming it."""
    n = len(scene.ACTION_COURSES_RAD)
    value = action
    if isinstance(value, np.ndarray):
        if value.shape not in ((), (1,)):
            raise ValueError(f"action must be a scalar integer in [0, {n}), got shape "
                             f"{value.shape}")
        value = value.reshape(()).item() if np.issubdtype(value.dtype, np.integer) else value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"action must be an integer in [0, {n}) (course index), got {action!r}")
    if not 0 <= int(value) < n:
        raise ValueError(f"action {int(value)} out of range; valid actions: 0..{n - 1}")
    return int(value)


def validate_course(action) -> float:
    """A course action in radians, finite and within [-pi, pi]; else ValueError naming it."""
    value = np.asarray(action)
    if value.shape not in ((), (1,)) or not np.issubdtype(value.dtype, np.number) or (
        np.issubdtype(value.dtype, np.bool_)
    ):
        raise ValueError(f"course action must be one number in radians, got {action!r}")
    course = float(value.reshape(()))
    if not (math.isfinite(course) and -math.pi <= course <= math.pi):
        raise ValueError(f"course action must be a finite angle in [-pi, pi] rad, got {action!r}")
    return course
