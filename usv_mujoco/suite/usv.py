"""USV domain: the paper's path-planning main scene and its two sub-target scenes.

A USV with Fossen 3-DOF dynamics starts at the bottom of a 20 m x 20 m arena; a goal rectangle
lies at the top and three obstacle vessels cross from top to bottom along A* paths, avoiding
each other with ORCA but not the USV. All scene constants live in `usv_mujoco.suite.constants`.

Tasks: ``usv_mujoco.suite.load("usv", name)`` for each entry of `usv_mujoco.suite.task_table.TASKS`
(the three main-scene tasks carry dm_control's ``benchmarking`` tag, the two sub-target scenes
are training aids). What each scene observes, rewards and calls success is its
`usv_mujoco.suite.scenes.SceneSpec`; the tables of the tasks, actions, observations and rewards
are written from those modules by `usv_mujoco.suite.tables` (the manual's "Scenes, tasks and
rewards", ``docs/concepts/scenes.md``), so no number is repeated here.

Action space (``action_mode``): ``"discrete"`` (default, the paper's) is a ``DiscreteArray``
over the courses of `usv_mujoco.suite.constants.ACTION_COURSES_RAD`, each held at the cruise
speed for one control step; anything that is not an integer index raises ValueError and leaves
the environment as it was. ``"course"`` is a ``BoundedArray(())`` of float64 in [-pi, pi]: any
course over ground in radians for the autopilot, for planners such as A* + ORCA.

Observations (``OrderedDict``, float64, world frame, metres; each scene has a subset, its
`SceneSpec.observations`): the entries of `usv_mujoco.suite.observations.ENTRIES`, clipped to
their specs' bounds. Obstacle positions are the true ones, or noisy (``sensor_noise_std``) and
optionally Kalman tracked (``tracker="kalman"``).

Rewards (`usv_mujoco.suite.scenes.Rewards`, the paper's eqs. (6)-(8)): the first case that
applies counts, collision, success, near miss, else progress. A collision is penalised on the
step it begins. Leaving the arena counts as a collision with its edge (penalty, episode ends;
our addition). Episodes end (discount 0) on success, on collision when
``terminate_on_collision`` (default True; False records the collision and goes on, as the
paper's evaluation counts goal reaching and collisions separately), or on leaving the arena;
they are truncated at the time limit (discount 1). ``task.reward_terms`` holds the last step's
reward broken down and ``task.flags`` the episode's success flags and path statistics.
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np
from dm_control.rl import control
from dm_control.utils import containers
from dm_env import specs

from usv_mujoco.suite import constants
from usv_mujoco.suite.batch import BatchEnvironment, check_seeds, check_threads, split
from usv_mujoco.suite.environment import USVEnvironment, environment_settings
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.physics import make_physics
from usv_mujoco.suite.scenes import Readings, scene_spec
from usv_mujoco.suite.task import (
    TaskSettings,
    USVTask,
    action_spec,
    check_action_mode,
    check_time_limit,
    make_core,
)
from usv_mujoco.suite.task_table import MAX_EPISODE_STEPS, TASKS, TaskEntry, task_entry

SUITE = containers.TaggedTasks()

TASK_KWARGS = (
    "random",
    "vessel",
    "current",
    "max_random_current",
    "sensor_noise_std",
    "tracker",
    "terminate_on_collision",
    "time_limit",
    "action_mode",
    "profile",
    "wind",
    "waves",
    "environment_kwargs",
)
"""Keyword arguments every task factory accepts (``profile``: ``"default"``, ``"paper"`` or a
`usv_mujoco.suite.scenes.Readings`; the scenes' readings of the paper's text; ``wind``: a
`usv_mujoco.vessel.wind.WindField`, ``waves``: a `usv_mujoco.vessel.waves.SeaState`)."""
BATCH_TASK_KWARGS = tuple(k for k in TASK_KWARGS if k not in ("random", "environment_kwargs"))
"""Keyword arguments `load_batch` accepts (its environments are seeded by ``seeds``)."""

@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """The static facts of a task: what its environments' specs say, known without building
    one (`task_spec`)."""

    name: str
    """The task."""
    scene: str
    """The scene it plays."""
    observation_spec: collections.OrderedDict
    """Each observation entry's dm_env spec, in order (its keys: the layout)."""
    action_spec: specs.BoundedArray
    """The spec of its action mode (five course indices, or a course in rad)."""
    time_limit_s: float
    """An episode's default time limit (s)."""
    max_episode_steps: int
    """Control steps of that limit (the Gymnasium ids' ``max_episode_steps``)."""

    @property
    def observation_keys(self) -> tuple[str, ...]:
        """The observation entries, in order."""
        return tuple(self.observation_spec)


def task_spec(task_name: str, profile: str | Readings | None = None,
              action_mode: str = "discrete") -> TaskSpec:
    """The `TaskSpec` of task ``task_name`` under ``profile``'s readings in ``action_mode``,
    from its scene spec; unknown names list the valid ones."""
    entry = task_entry(task_name)
    keys = scene_spec(entry.scene, profile).observations
    return TaskSpec(entry.name, entry.scene, observation_spec(keys),
                    action_spec(check_action_mode(action_mode)), constants.TIME_LIMIT_S,
                    MAX_EPISODE_STEPS)


def _environment(task_name: str, random=None, environment_kwargs: dict | None = None,
                 time_limit=None, **kwargs) -> control.Environment:
    entry = task_entry(task_name)
    scene_name = entry.scene
    settings = TaskSettings(**{**entry.defaults, **kwargs})
    free = environment_settings(time_limit, environment_kwargs)
    physics = make_physics(settings.vessel, None, scene_spec(scene_name).has_obstacles,
                           free.physics_timestep)
    task = USVTask(scene_name, settings, random)
    return USVEnvironment(physics, task, time_limit=free.time_limit,
                          flat_observation=free.flat_observation)


def load_batch(task_name: str, num_envs: int, seeds=None, threads=None,
               **kwargs) -> BatchEnvironment:
    """``num_envs`` environments of ``task_name`` in one `BatchEnvironment`.

    ``seeds``: one integer per environment (as a single environment's ``random``), an integer
    s for s, s + 1, ..., or None for fresh entropy; ``threads``: the sub-batches stepped
    concurrently (`check_threads`; None: the cores this process may use, at most
    ``num_envs``); ``kwargs``: `BATCH_TASK_KWARGS`.
    """
    seeds = check_seeds(seeds, num_envs)
    threads = check_threads(threads, num_envs)
    entry = task_entry(task_name)
    kwargs = {**entry.defaults, **kwargs}
    time_limit = check_time_limit(kwargs.pop("time_limit", constants.TIME_LIMIT_S))
    settings = TaskSettings(**kwargs)
    core = make_core(entry.scene, settings, num_envs)
    physics = [make_physics(settings.vessel, size, core.spec.has_obstacles)
               for size in split(num_envs, threads)]
    return BatchEnvironment(core, physics, [np.random.RandomState(s) for s in seeds],
                            action_mode=settings.action_mode,
                            time_limit_s=time_limit,
                            control_timestep_s=constants.CONTROL_TIMESTEP_S)


def _factory(entry: TaskEntry):
    """The suite's factory of task ``entry``: ``factory(**task_kwargs)``."""

    def factory(**kwargs) -> control.Environment:
        return _environment(entry.name, **kwargs)

    factory.__name__ = factory.__qualname__ = entry.name
    factory.__doc__ = entry.summary
    return factory


for _entry in TASKS.values():
    SUITE.add(*_entry.tags)(_factory(_entry))
