"""The Gymnasium ids of the suite's tasks and their registration, without loading the suite.

Registering only names the entry points (``module:Class`` strings) of the tasks of
`usv_mujoco.suite.task_table`, so it imports gymnasium and nothing of the simulator; the suite
(MuJoCo, dm_control, the scenes) loads when an environment is made, as Gymnasium's own MuJoCo
environments do.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as _err:  # tests/test_gym.py hides gymnasium to check this message
    raise ImportError(
        "usv_mujoco.gym needs gymnasium; install it with: pip install usv-mujoco[gymnasium]"
    ) from _err

# isort: split
# The task table imports no simulator; MAX_EPISODE_STEPS is every spec's max_episode_steps, so
# Gymnasium's TimeLimit ends the episodes.
from usv_mujoco.suite.task_table import MAX_EPISODE_STEPS, TASKS

ENTRY_POINT = "usv_mujoco.envs.gym_env:USVGymEnv"
VECTOR_ENTRY_POINT = "usv_mujoco.envs.vector:USVVectorEnv"
ID_SUFFIXES = {"raw": "", "scaled": "Scaled"}
"""Observation option -> the suffix of its ids' names, as Gymnasium names variants
(``LunarLanderContinuous``): the v0 ids keep the raw float64 observation, the ``Scaled`` ids
give the float32 scaled one out of the box, as Gymnasium's own discrete-action envs are
float32 and DQN scripts written for them (CleanRL's ``dqn.py``, SB3's ``ReplayBuffer``, which
keeps the observation's dtype) assume. The keys are
`usv_mujoco.envs.spaces.OBSERVATIONS` (a test keeps them equal)."""


def env_id(task_name: str, observation: str = "raw") -> str:
    """The Gymnasium id of a suite task: ``"path_planning"`` -> ``"USV/PathPlanning-v0"``;
    ``observation="scaled"`` -> ``"USV/PathPlanningScaled-v0"``."""
    if observation not in ID_SUFFIXES:
        raise ValueError(f"unknown observation {observation!r}; valid: {list(ID_SUFFIXES)}")
    name = "".join(word.capitalize() for word in task_name.split("_"))
    return f"USV/{name}{ID_SUFFIXES[observation]}-v0"


ENV_IDS: dict[str, str] = {env_id(task): task for task in TASKS}
"""Gymnasium id -> suite task name: the v0 ids (raw observation, float64)."""
SCALED_ENV_IDS: dict[str, str] = {env_id(task, "scaled"): task for task in TASKS}
"""Gymnasium id -> suite task name: the ``Scaled`` ids (``observation="scaled"``, float32)."""


def register_envs() -> None:
    """Register every ``USV/...-v0`` id with Gymnasium (a no-op for ids already there)."""
    variants = ((ENV_IDS, {}), (SCALED_ENV_IDS, {"observation": "scaled"}))
    for ids, kwargs in variants:
        for gym_id, task in ids.items():
            if gym_id not in gymnasium.registry:
                gymnasium.register(
                    id=gym_id,
                    entry_point=ENTRY_POINT,
                    vector_entry_point=VECTOR_ENTRY_POINT,
                    kwargs={"task_name": task, **kwargs},
                    max_episode_steps=MAX_EPISODE_STEPS,
                )
