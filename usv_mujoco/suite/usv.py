"""USV domain: the paper's path-planning main scene and its two sub-target scenes.

A USV with Fossen 3-DOF dynamics starts at the bottom of a 20 m x 20 m arena; a goal rectangle
lies at the top and three obstacle vessels cross from top to bottom along A* paths, avoiding
each other with ORCA but not the USV. All scene constants live in `usv_mujoco.suite.scene`.

Tasks (``usv_mujoco.suite.load("usv", name)``):

| task                    | obstacles | goal | reward | success                              |
|-------------------------|-----------|------|--------|--------------------------------------|
| obstacle_avoidance      | 3         | no   | (6)    | y above every obstacle's, no contact |
| goal_approaching        | none      | yes  | (7)    | touches the goal rectangle           |
| path_planning           | 3         | yes  | (8)    | goal reached, never collided         |
| path_planning_current   | 3         | yes  | (8)    | as above; current up to 0.3 m/s      |
| path_planning_noisy     | 3         | yes  | (8)    | as above; obstacle noise 0.2 m, KF   |

Action space: ``DiscreteArray(5)``; action k asks the autopilot for course 45 k degrees from
+x (0 east, 90 north towards the goal, 180 west) at the 1 m/s cruise speed, held for one
0.2 s control step (5 physics substeps of 0.04 s). Anything that is not an integer in [0, 4]
raises ValueError and leaves the environment as it was.

Observations (``OrderedDict``, float64, world frame, metres; each scene has a subset):

| key                  | shape     | content                                            | scenes   |
|----------------------|-----------|----------------------------------------------------|----------|
| usv_positions        | (3, 2)    | own (x, y) at t-2, t-1, t (paper eq. 3-5)          | all      |
| heading              | (2,)      | (cos psi, sin psi) of the hull                     | all      |
| body_velocity        | (3,)      | surge u (m/s), sway v (m/s), yaw rate r (rad/s)    | all      |
| obstacle_positions   | (3, 3, 2) | per obstacle, (x, y) at t-2, t-1, t as sensed      | OA, main |
| goal_offset          | (2,)      | goal centre minus own position at t                | GA, main |

Obstacle positions are the true ones, or noisy (``sensor_noise_std``) and optionally Kalman
tracked (``tracker="kalman"``). The goal enters relative to the vessel: the paper's goal
position at t, with the own position at t already in the observation, carries the same
information. Entries are clipped to the specs' bounds.

Rewards (d = centre distance to the nearest obstacle, 1 m = sum of radii; in the last column
d is the distance from the vessel's centre to the goal rectangle, the paper's dist); the first
case that applies counts:

| scene (eq.) | collision d <= 1 | success | near miss 1 < d < 1.05 | otherwise               |
|-------------|------------------|---------|------------------------|-------------------------|
| OA (6)      | -2               | +1.5    | -0.5                   | 0.3 (y - y_prev) - 0.015  |
| GA (7)      | n/a (edge: -1.5) | +1.5    | n/a                    | 0.2 (d_prev - d) - 0.005  |
| main (8)    | -1.5             | +1.5    | -0.5                   | 0.5 (d_prev - d) - 0.005  |

A collision is penalised on the step it begins. Leaving the arena counts as a collision with
its edge (penalty, episode ends; our addition). Episodes end (discount 0) on success, on
collision when ``terminate_on_collision`` (default True; False records the collision and goes
on, as the paper's evaluation counts goal reaching and collisions separately), or on leaving
the arena; they are truncated after 60 s (discount 1). ``task.reward_terms`` holds the last
step's reward broken down and ``task.flags`` the episode's success flags and path statistics.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import numbers

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from usv_mujoco.autopilot import Autopilot
from usv_mujoco.params import VesselParams
from usv_mujoco.physics import VesselDynamics, as_current, set_planar_state
from usv_mujoco.sensing import ObstacleSensor
from usv_mujoco.suite import scene
from usv_mujoco.traffic import ObstacleTraffic, TrafficConfig
from usv_mujoco.vessel import build_model

SUITE = containers.TaggedTasks()

SCENES = ("obstacle_avoidance", "goal_approaching", "path_planning")
"""The paper's two sub-target scenes and its main scene."""

OBSTACLE_BODIES = ("obstacle_0", "obstacle_1", "obstacle_2")
GOAL_BODY = "goal"

SCENE_OBSERVATIONS = {
    "obstacle_avoidance": ("usv_positions", "heading", "body_velocity", "obstacle_positions"),
    "goal_approaching": ("usv_positions", "heading", "body_velocity", "goal_offset"),
    "path_planning": (
        "usv_positions", "heading", "body_velocity", "obstacle_positions", "goal_offset"
    ),
}
"""Observation keys of each scene, in order; a sub-scene's keys are a subset of the main's."""

_POSITION_BOUND_M = scene.ARENA_HALF_SIZE_M + 2.0
_VELOCITY_BOUND = 5.0
_OBSERVATION_BOUNDS = {
    "usv_positions": ((3, 2), _POSITION_BOUND_M),
    "heading": ((2,), 1.0),
    "body_velocity": ((3,), _VELOCITY_BOUND),
    "obstacle_positions": ((3, 3, 2), _POSITION_BOUND_M),
    "goal_offset": ((2,), 2.0 * _POSITION_BOUND_M),
}

_TRAFFIC = TrafficConfig(
    radius_m=scene.OBSTACLE_RADIUS_M,
    cruise_speed_m_s=scene.OBSTACLE_MAX_SPEED_M_S,
    arena_half_size_m=scene.ARENA_HALF_SIZE_M,
    grid_resolution_m=scene.ASTAR_GRID_RESOLUTION_M,
    lookahead_m=scene.PATH_LOOKAHEAD_M,
    orca_time_horizon_s=scene.OBSTACLE_ORCA_TIME_HORIZON_S,
    orca_neighbor_dist_m=scene.OBSTACLE_ORCA_NEIGHBOR_DIST_M,
    orca_safety_margin_m=scene.OBSTACLE_ORCA_SAFETY_MARGIN_M,
)

TASK_KWARGS = (
    "random",
    "vessel",
    "current",
    "max_random_current",
    "sensor_noise_std",
    "tracker",
    "terminate_on_collision",
    "time_limit",
    "environment_kwargs",
)
"""Keyword arguments every task factory accepts."""


def make_physics(vessel: VesselParams) -> Physics:
    """The arena compiled for ``vessel`` at the scenes' physics timestep."""
    model = build_model(vessel, "arena.xml", physics_timestep=scene.PHYSICS_TIMESTEP_S)
    physics = Physics.from_model(wrapper.MjModel(model))
    physics.configure(vessel)
    return physics


def _environment(
    scene_name: str,
    *,
    random=None,
    vessel: VesselParams | None = None,
    current=None,
    max_random_current: float = 0.0,
    sensor_noise_std: float = 0.0,
    tracker: str = "none",
    terminate_on_collision: bool = True,
    time_limit: float = scene.TIME_LIMIT_S,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    vessel = vessel or VesselParams.preset("paper")
    if not isinstance(vessel, VesselParams):
        raise ValueError(f"vessel must be a VesselParams, got {type(vessel).__name__}")
    physics = make_physics(vessel)
    task = USVTask(
        scene_name,
        vessel=vessel,
        current=current,
        max_random_current=max_random_current,
        sensor_noise_std=sensor_noise_std,
        tracker=tracker,
        terminate_on_collision=terminate_on_collision,
        random=random,
    )
    kwargs = dict(environment_kwargs or {})
    return control.Environment(
        physics,
        task,
        time_limit=time_limit,
        control_timestep=scene.CONTROL_TIMESTEP_S,
        **kwargs,
    )


@SUITE.add("paper", "sub_target")
def obstacle_avoidance(**kwargs) -> control.Environment:
    """The paper's dynamic obstacle avoidance sub-target scene."""
    return _environment("obstacle_avoidance", **kwargs)


@SUITE.add("paper", "sub_target")
def goal_approaching(**kwargs) -> control.Environment:
    """The paper's goal approaching sub-target scene (no obstacles)."""
    return _environment("goal_approaching", **kwargs)


@SUITE.add("paper", "main")
def path_planning(**kwargs) -> control.Environment:
    """The paper's path-planning main scene: random goal, three moving obstacles."""
    return _environment("path_planning", **kwargs)


@SUITE.add("beyond_paper", "main")
def path_planning_current(**kwargs) -> control.Environment:
    """The main scene in a uniform current drawn per episode (speed up to 0.3 m/s)."""
    kwargs.setdefault("max_random_current", scene.MAX_CURRENT_M_S)
    return _environment("path_planning", **kwargs)


@SUITE.add("beyond_paper", "main")
def path_planning_noisy(**kwargs) -> control.Environment:
    """The main scene with noisy obstacle sensing (0.2 m) behind a Kalman tracker."""
    kwargs.setdefault("sensor_noise_std", scene.NOISY_SENSOR_STD_M)
    kwargs.setdefault("tracker", "kalman")
    return _environment("path_planning", **kwargs)


class Physics(mujoco.Physics):
    """The arena's physics with named accessors; `step` applies hydrodynamics every substep."""

    def configure(self, vessel: VesselParams, current: tuple[float, float] = (0.0, 0.0)) -> None:
        """Attach the vessel's hydrodynamics (call once after construction)."""
        self.vessel_params = vessel
        self._current = as_current(current)
        self._bind()

    def _bind(self) -> None:
        model, data = self.model.ptr, self.data.ptr
        self._dynamics = VesselDynamics(model, data, self.vessel_params, self._current)
        self._bound_data = data
        ids = [int(model.body_mocapid[model.body(name).id]) for name in OBSTACLE_BODIES]
        if ids != list(range(ids[0], ids[0] + len(ids))):
            raise ValueError(f"obstacle bodies must be consecutive mocap bodies, got ids {ids}")
        self._goal_mocap = int(model.body_mocapid[model.body(GOAL_BODY).id])
        self._mocap_pos = data.mocap_pos
        self._obstacle_rows = slice(ids[0], ids[0] + len(ids))
        self._obstacle_xy = data.mocap_pos[self._obstacle_rows, :2]
        """A view of the obstacles' mocap (x, y): writes move the bodies."""
        self.obstacle_velocities = np.zeros((len(ids), 2))
        """Velocity (n, 2) the obstacles move at during the present control step (m/s)."""
        self._glide_velocity = np.zeros_like(data.mocap_pos)
        self._substep_times: dict[int, np.ndarray] = {}
        """Times (s) of the substeps of a step of n substeps, by n, shaped for broadcasting."""
        self.contact_in_last_step = False
        """Whether MuJoCo reported a hull-obstacle contact during the last `step`."""

    @property
    def dynamics(self) -> VesselDynamics:
        """The vessel's hydrodynamics, bound to this physics' data."""
        if self._bound_data is not self.data.ptr:
            self._bind()
        return self._dynamics

    def set_current(self, current: tuple[float, float]) -> None:
        """Set the uniform world-frame current (m/s)."""
        self._current = as_current(current)
        self.dynamics.current = self._current

    def current(self) -> tuple[float, float]:
        """The uniform world-frame current (m/s)."""
        return self._current

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` substeps: hydrodynamic forcing, obstacles moved, contacts noted."""
        dynamics = self.dynamics
        model, data = self.model.ptr, self.data.ptr
        mocap = self._mocap_pos
        # Obstacle bodies glide at constant velocity through the substeps: precompute them all.
        velocity = self._glide_velocity
        velocity[self._obstacle_rows, :2] = self.obstacle_velocities
        times = self._substep_times.get(nstep)
        if times is None:
            times = model.opt.timestep * np.arange(1, nstep + 1)[:, None, None]
            self._substep_times[nstep] = times
        glide = mocap + times * velocity
        contact = False
        with self.check_invalid_state():
            for k in range(nstep):
                dynamics.apply()
                mj.mj_step(model, data)
                np.copyto(mocap, glide[k])
                contact = contact or data.ncon > 0
            mj.mj_kinematics(model, data)  # body poses at the new state, for rendering
        self.contact_in_last_step = contact

    def usv_position(self) -> np.ndarray:
        """Vessel position (x, y) in metres."""
        x, y, _ = self.dynamics.pose()
        return np.array([x, y])

    def usv_heading(self) -> float:
        """Vessel heading psi (rad, counter-clockwise from east)."""
        return self.dynamics.pose()[2]

    def usv_body_velocity(self) -> np.ndarray:
        """Body-frame velocity over ground (u m/s, v m/s, r rad/s)."""
        return np.array(self.dynamics.body_velocity())

    def set_usv_pose(self, x: float, y: float, psi: float) -> None:
        """Place the vessel at rest at (x, y) with heading psi."""
        set_planar_state(self.data.ptr, self.dynamics.index, (x, y, psi))

    def obstacle_positions(self) -> np.ndarray:
        """True obstacle positions (n, 2) in metres."""
        return self._obstacle_xy.copy()

    def set_obstacle_positions(self, positions: np.ndarray) -> None:
        """Place the obstacles at ``positions`` (n, 2)."""
        self._obstacle_xy[:] = positions

    def goal_position(self) -> np.ndarray:
        """Centre (x, y) of the goal rectangle in metres."""
        return self._mocap_pos[self._goal_mocap, :2].copy()

    def set_goal_position(self, centre: np.ndarray) -> None:
        """Move the goal rectangle's centre to ``centre`` (x, y)."""
        self._mocap_pos[self._goal_mocap, :2] = centre

    def usv_to_goal(self) -> float:
        """Distance from the vessel's centre to the goal rectangle (0 inside it), metres."""
        x, y, _ = self.dynamics.pose()
        gx, gy = self._mocap_pos[self._goal_mocap, :2].tolist()
        dx = abs(x - gx) - 0.5 * scene.GOAL_SIZE_M[0]
        dy = abs(y - gy) - 0.5 * scene.GOAL_SIZE_M[1]
        return math.hypot(max(dx, 0.0), max(dy, 0.0))

    def obstacle_distances(self) -> np.ndarray:
        """Centre distances (n,) from the vessel to each obstacle, metres."""
        return np.linalg.norm(self.obstacle_positions() - self.usv_position(), axis=1)


@dataclasses.dataclass
class EpisodeFlags:
    """What happened so far in the episode: success flags and path statistics."""

    scene: str
    collided: bool = False
    """The vessel touched an obstacle (or left the arena) at some step."""
    left_arena: bool = False
    """The vessel left the arena."""
    goal_reached: bool = False
    """The vessel touched the goal rectangle."""
    obstacles_passed: bool = False
    """The vessel got above every obstacle's y before any collision (avoidance success)."""
    path_length_m: float = 0.0
    """Distance the vessel travelled over ground."""
    steps: int = 0
    """Control steps taken."""
    time_s: float = 0.0
    """Episode time elapsed (s)."""
    time_to_goal_s: float = math.nan
    """Time at which the goal was reached (NaN if not reached)."""
    min_clearance_m: float = math.inf
    """Smallest surface-to-surface distance to any obstacle (negative: overlap)."""

    @property
    def success(self) -> bool:
        """The scene's own success: avoidance, goal, or goal without collision."""
        if self.scene == "obstacle_avoidance":
            return self.obstacles_passed and not self.collided
        if self.scene == "goal_approaching":
            return self.goal_reached
        return self.goal_reached and not self.collided

    @property
    def path_planning_success(self) -> bool:
        """Goal reached with no collision."""
        return self.goal_reached and not self.collided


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
        random=None,
    ) -> None:
        if scene_name not in SCENES:
            raise ValueError(f"unknown scene {scene_name!r}; valid scenes: {list(SCENES)}")
        max_random_current = float(max_random_current)
        if not (math.isfinite(max_random_current) and max_random_current >= 0):
            raise ValueError(f"max_random_current must be >= 0 (m/s), got {max_random_current}")
        if current is not None and max_random_current > 0:
            raise ValueError("give either a fixed current or max_random_current, not both")
        self.scene = scene_name
        self.vessel = vessel
        self.fixed_current = None if current is None else as_current(current)
        self.max_random_current = max_random_current
        self.terminate_on_collision = bool(terminate_on_collision)
        self.sensor = ObstacleSensor(float(sensor_noise_std), tracker, scene.CONTROL_TIMESTEP_S)
        self.autopilot = Autopilot(vessel)
        self.has_obstacles = scene_name != "goal_approaching"
        self.has_goal = scene_name != "obstacle_avoidance"
        self._keys = SCENE_OBSERVATIONS[scene_name]
        self._penalties = {
            "obstacle_avoidance": (-2.0, 0.3, 0.015),
            "goal_approaching": (-1.5, 0.2, 0.005),
            "path_planning": (-1.5, 0.5, 0.005),
        }[scene_name]
        self.traffic: ObstacleTraffic | None = None
        self.flags = EpisodeFlags(scene_name)
        self.reward_terms: dict[str, float] = {}
        self.last_course_rad = scene.USV_START_HEADING_RAD
        """Course (rad) commanded at the last step."""
        self._course_override: float | None = None
        super().__init__(random=random)

    # -- episode set-up ------------------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        rng = self.random
        if self.scene == "goal_approaching":
            x = rng.uniform(*scene.GOAL_SCENE_START_X_M)
            y = rng.uniform(*scene.GOAL_SCENE_START_Y_M)
        else:
            x, y = rng.uniform(*scene.USV_START_X_M), scene.USV_START_Y_M
        physics.set_usv_pose(x, y, scene.USV_START_HEADING_RAD)
        physics.data.act[:] = 0.0
        physics.data.ctrl[:] = 0.0

        goal_x = rng.uniform(*scene.GOAL_CENTRE_X_M) if self.has_goal else 0.0
        goal_y = scene.GOAL_CENTRE_Y_M if self.has_goal else 100.0
        physics.set_goal_position(np.array([goal_x, goal_y]))

        if self.has_obstacles:
            half = 0.5 * scene.OBSTACLE_SQUARE_SIDE_M
            starts = np.asarray(scene.OBSTACLE_START_CENTRES_M) + rng.uniform(-half, half, (3, 2))
            ends = np.asarray(scene.OBSTACLE_END_CENTRES_M) + rng.uniform(-half, half, (3, 2))
        else:
            starts = ends = np.asarray(scene.OBSTACLE_PARKING_M)
        self.traffic = ObstacleTraffic(_TRAFFIC, starts, ends) if self.has_obstacles else None
        physics.set_obstacle_positions(starts)
        physics.obstacle_velocities = np.zeros((3, 2))

        if self.max_random_current > 0:
            speed = rng.uniform(0.0, self.max_random_current)
            angle = rng.uniform(-math.pi, math.pi)
            physics.set_current((speed * math.cos(angle), speed * math.sin(angle)))
        else:
            physics.set_current(self.fixed_current or (0.0, 0.0))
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
        self._course_override = None

    # -- stepping ------------------------------------------------------------------------------
    def override_next_course(self, course_rad: float) -> None:
        """Use this course (rad) instead of the next discrete action's, for one step.

        For planners that command continuous courses (A* + ORCA): set it, then call
        ``env.step`` with any valid action, which is then validated but not used.
        """
        course = float(course_rad)
        if not math.isfinite(course):
            raise ValueError(f"course must be a finite angle in radians, got {course_rad!r}")
        self._course_override = course

    def before_step(self, action, physics: Physics) -> None:
        index = validate_action(action)
        course = scene.ACTION_COURSES_RAD[index]
        if self._course_override is not None:
            course, self._course_override = self._course_override, None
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
        physics.data.ctrl[dynamics.index.actuators] = thrust
        if self.traffic is not None:
            physics.obstacle_velocities = self.traffic.step(scene.CONTROL_TIMESTEP_S).copy()

    def after_step(self, physics: Physics) -> None:
        own = physics.usv_position()
        flags = self.flags
        last = self._own_history[-1]
        flags.path_length_m += math.hypot(own[0] - last[0], own[1] - last[1])
        flags.steps += 1
        flags.time_s = flags.steps * scene.CONTROL_TIMESTEP_S
        self._own_history.append(own)
        contact_distance = self.vessel.hull_radius + scene.OBSTACLE_RADIUS_M
        nearest = math.inf
        if self.has_obstacles:
            obstacles = physics.obstacle_positions()
            seen = self.sensor.observe(obstacles, self.random)
            self._obstacle_history.append(seen)
            offsets = (obstacles - own).tolist()
            nearest = min(math.hypot(dx, dy) for dx, dy in offsets)
            flags.min_clearance_m = min(flags.min_clearance_m, nearest - contact_distance)

        collision_penalty, gain, step_cost = self._penalties
        terms: dict[str, float] = {}
        terminal = False
        touching = self.has_obstacles and (
            nearest <= contact_distance or physics.contact_in_last_step
        )
        new_contact = touching and not self._in_contact
        self._in_contact = touching
        left = bool(np.any(np.abs(own) > scene.ARENA_HALF_SIZE_M))
        if left:
            flags.left_arena = True
            flags.collided = True
            terms["collision"] = collision_penalty
            terminal = True
        elif new_contact:
            flags.collided = True
            terms["collision"] = collision_penalty
            terminal = self.terminate_on_collision

        goal_distance = physics.usv_to_goal()
        if self.has_goal and not flags.goal_reached and goal_distance <= self.vessel.hull_radius:
            flags.goal_reached = True
            flags.time_to_goal_s = flags.time_s
        if self.has_obstacles and not flags.obstacles_passed and not flags.collided:
            flags.obstacles_passed = bool(own[1] > obstacles[:, 1].max())

        scene_success = (
            flags.obstacles_passed if self.scene == "obstacle_avoidance" else flags.goal_reached
        )
        if "collision" not in terms:
            if scene_success:
                terms["success"] = 1.5
                terminal = True
            elif self.has_obstacles and contact_distance < nearest < (
                contact_distance + scene.NEAR_MISS_MARGIN_M
            ):
                terms["near_miss"] = -0.5
            elif self.scene == "obstacle_avoidance":
                terms["progress"] = gain * (own[1] - self._previous_y) - step_cost
            else:
                terms["progress"] = gain * (self._previous_goal_distance - goal_distance)
                terms["progress"] -= step_cost
        self._previous_y = own[1]
        self._previous_goal_distance = goal_distance
        self.reward_terms = terms
        self._reward = float(sum(terms.values()))
        self._terminal = terminal

    def get_reward(self, physics: Physics) -> float:
        return self._reward

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self._terminal else None

    # -- observations --------------------------------------------------------------------------
    def observation_spec(self, physics: Physics) -> collections.OrderedDict:
        spec = collections.OrderedDict()
        for key in self._keys:
            shape, bound = _OBSERVATION_BOUNDS[key]
            spec[key] = specs.BoundedArray(shape, np.float64, -bound, bound, name=key)
        return spec

    def action_spec(self, physics: Physics) -> specs.DiscreteArray:
        return specs.DiscreteArray(len(scene.ACTION_COURSES_RAD), dtype=np.int64, name="course")

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        own = self._own_history[-1]
        for key in self._keys:
            if key == "usv_positions":
                value = np.array(self._own_history)
            elif key == "heading":
                psi = physics.usv_heading()
                value = np.array([math.cos(psi), math.sin(psi)])
            elif key == "body_velocity":
                value = physics.usv_body_velocity()
            elif key == "obstacle_positions":
                value = np.stack(self._obstacle_history, axis=1)
            else:
                value = physics.goal_position() - own
            bound = _OBSERVATION_BOUNDS[key][1]
            np.minimum(value, bound, out=value)
            obs[key] = np.maximum(value, -bound, out=value)
        return obs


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
