"""usv-mujoco for Gymnasium users: ``import usv_mujoco.gym`` registers the ``USV/*-v0`` ids.

| id                             | suite task            |
|--------------------------------|-----------------------|
| ``USV/ObstacleAvoidance-v0``   | obstacle_avoidance    |
| ``USV/GoalApproaching-v0``     | goal_approaching      |
| ``USV/PathPlanning-v0``        | path_planning         |
| ``USV/PathPlanningCurrent-v0`` | path_planning_current |
| ``USV/PathPlanningNoisy-v0``   | path_planning_noisy   |
| ``USV/PathPlanningWind-v0``    | path_planning_wind    |
| ``USV/PathPlanningWaves-v0``   | path_planning_waves   |
| ``USV/PathPlanningStorm-v0``   | path_planning_storm   |

The v0 ids give the raw observation (float64, the suite's own); each has a ``Scaled`` twin,
``USV/PathPlanningScaled-v0`` and so on (`SCALED_ENV_IDS`), registered with
``observation="scaled"``: float32 out of the box, as DQN scripts written for Gymnasium's
discrete-action envs assume.

Every spec has ``max_episode_steps=300`` (60 s of 0.2 s steps) and both entry points:
`gymnasium.make` gives a `USVGymEnv` (`usv_mujoco.envs.gym_env`), `gymnasium.make_vec` a native
`USVVectorEnv` (`usv_mujoco.envs.vector`). With nothing imported first, name the module in the
id, ``gymnasium.make("usv_mujoco.gym:USV/PathPlanning-v0")``: Gymnasium imports it, which is
how spawned worker processes (SB3's ``SubprocVecEnv``, ``AsyncVectorEnv``) find the ids
(Gymnasium 1.0 dropped its entry-point plugin discovery). Importing this module loads
gymnasium but not the simulator; the classes below load on first use.

This module is the public import path and nothing more: the ids and their registration are
`usv_mujoco.envs.registration`'s, the environments `usv_mujoco.envs.gym_env`'s and
`usv_mujoco.envs.vector`'s.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from usv_mujoco.envs.registration import (
    ENV_IDS,
    MAX_EPISODE_STEPS,
    SCALED_ENV_IDS,
    env_id,
    register_envs,
)

if TYPE_CHECKING:  # for readers and type checkers; at run time `__getattr__` loads them
    from usv_mujoco.envs.gym_env import USVGymEnv
    from usv_mujoco.envs.vector import USVVectorEnv

register_envs()

_LAZY = {"USVGymEnv": "usv_mujoco.envs.gym_env", "USVVectorEnv": "usv_mujoco.envs.vector"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "SCALED_ENV_IDS", "USVGymEnv", "USVVectorEnv",
           "env_id", "register_envs"]
