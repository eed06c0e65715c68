"""A task's dm_control `Environment`, and the ``environment_kwargs`` a scene leaves free.

As in dm_control, ``usv_mujoco.suite.load(..., environment_kwargs={...})`` hands these to the
environment rather than to the task:

| key              | default | meaning                                                          |
|------------------|---------|------------------------------------------------------------------|
| time_limit       | 60 s    | episode length in seconds (discount 1 at the limit); also a task |
|                  |         | argument, as in dm_control's own domains (not both at once)      |
| control_timestep | 0.2 s   | only the scenes' 0.2 s: the autopilot, the obstacle traffic and  |
|                  |         | the tracker run at it                                            |
| n_sub_steps      | 5       | physics steps per 0.2 s control step: the physics timestep       |
|                  |         | becomes 0.2 s / n_sub_steps (0.04 s by default)                  |
| flat_observation | False   | one float64 vector under ``"observations"`` (dm_control's key),  |
|                  |         | the entries in their table order; the spec is flat too           |
"""

from __future__ import annotations

import collections
import dataclasses
import numbers

import dm_env
import mujoco
import numpy as np
from dm_control.rl import control
from dm_env import specs

from usv_mujoco.suite import constants
from usv_mujoco.suite.batch import BatchEnvironment
from usv_mujoco.suite.physics import Physics
from usv_mujoco.suite.task import USVTask, check_time_limit

ENVIRONMENT_KWARGS = ("time_limit", "control_timestep", "n_sub_steps", "flat_observation")
"""The keys ``environment_kwargs`` accepts."""


@dataclasses.dataclass(frozen=True)
class EnvironmentSettings:
    """Checked ``environment_kwargs``."""

    time_limit: float
    """Episode length (s); inf: none."""
    flat_observation: bool
    """Whether observations are one flat vector."""
    physics_timestep: float | None
    """Physics timestep (s) that ``n_sub_steps`` asks for; None: the scenes' own."""


def _physics_timestep(control_timestep, n_sub_steps) -> float | None:
    if control_timestep is not None and n_sub_steps is not None:
        raise ValueError("give either n_sub_steps or control_timestep, not both (as dm_control)")
    if control_timestep is not None and not (
            isinstance(control_timestep, numbers.Real) and not isinstance(control_timestep, bool)
            and abs(control_timestep - constants.CONTROL_TIMESTEP_S) <= 1e-9):
        raise ValueError(f"control_timestep must be the scenes' {constants.CONTROL_TIMESTEP_S} s "
                         f"(the autopilot, obstacle traffic and tracker run at it), got "
                         f"{control_timestep!r}; n_sub_steps sets the physics steps within it")
    if n_sub_steps is None:
        return None
    if isinstance(n_sub_steps, bool) or not isinstance(n_sub_steps, numbers.Integral) or (
            n_sub_steps < 1):
        raise ValueError(f"n_sub_steps must be an integer >= 1, got {n_sub_steps!r}")
    return constants.CONTROL_TIMESTEP_S / int(n_sub_steps)


def environment_settings(time_limit, environment_kwargs: dict | None) -> EnvironmentSettings:
    """The checked settings of a task argument ``time_limit`` (None: not given) and
    ``environment_kwargs``; ValueError naming a bad or unknown one."""
    kwargs = dict(environment_kwargs or {})
    unknown = sorted(set(kwargs) - set(ENVIRONMENT_KWARGS))
    if unknown:
        raise ValueError(f"unknown environment_kwargs {unknown}; valid environment_kwargs: "
                         f"{list(ENVIRONMENT_KWARGS)}")
    if "time_limit" in kwargs and time_limit is not None:
        raise ValueError("time_limit given twice: as a task argument and in environment_kwargs")
    time_limit = kwargs.get("time_limit",
                            constants.TIME_LIMIT_S if time_limit is None else time_limit)
    flat = kwargs.get("flat_observation", False)
    if not isinstance(flat, bool | np.bool_):
        raise ValueError(f"flat_observation must be True or False, got {flat!r}")
    return EnvironmentSettings(
        time_limit=check_time_limit(time_limit), flat_observation=bool(flat),
        physics_timestep=_physics_timestep(kwargs.get("control_timestep"),
                                           kwargs.get("n_sub_steps")))


_LAST = int(dm_env.StepType.LAST)
_STEP_TYPES = (dm_env.StepType.MID, dm_env.StepType.LAST)


class USVEnvironment(control.Environment):
    """dm_control's `Environment` of one scene, stepped as a `BatchEnvironment` of one.

    It has dm_control's interface and semantics (``physics``, ``task``, ``control_timestep``,
    ``reset``/``step`` with ``reward=None`` and ``discount=None`` at ``FIRST``, the step after
    ``LAST`` starting a new episode, flat observations under ``"observations"`` whose spec is
    flat too), and the batch's step limit, discounts, action checks and compiled step.
    """

    def __init__(self, physics: Physics, task: USVTask, *, time_limit: float,
                 flat_observation: bool) -> None:
        super().__init__(physics, task, time_limit=time_limit,
                         control_timestep=constants.CONTROL_TIMESTEP_S,
                         flat_observation=flat_observation)
        self._batch = BatchEnvironment(task.core, (physics,), (task.random,),
                                       action_mode=task.action_mode, time_limit_s=time_limit,
                                       control_timestep_s=constants.CONTROL_TIMESTEP_S)

    def reset(self) -> dm_env.TimeStep:
        self._reset_next_step = False
        with self._physics.reset_context():  # MuJoCo's data anew, then mj_forward
            self._batch.reset()
        if self._task.visualize_reward:
            self._physics.set_hull_rgba(None)
        return dm_env.restart(self._observation())

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        actions = np.asarray(action)
        step_type, reward, discount = self._batch.advance(
            actions.reshape(1) if actions.shape == () else actions)
        mujoco.mj_kinematics(self._physics.model.ptr, self._physics.data.ptr)  # poses to render
        if self._task.visualize_reward:
            self._physics.set_hull_rgba(self._task.hull_colour())
        last = bool(step_type[0] == _LAST)
        self._reset_next_step = last
        return dm_env.TimeStep(_STEP_TYPES[last], float(reward[0]), float(discount[0]),
                               self._observation())

    @property
    def batch(self) -> BatchEnvironment:
        """This environment as the batch of one it is (the same state and arena): what the
        episode engine plays (`agents.episodes.play`)."""
        return self._batch

    def action_spec(self) -> specs.BoundedArray:
        return self._batch.action_spec()

    def observation_spec(self) -> collections.OrderedDict:
        spec = self._batch.observation_spec()
        if not self._flat_observation:
            return spec
        entries = spec.values()
        low = np.concatenate([np.broadcast_to(e.minimum, e.shape).ravel() for e in entries])
        high = np.concatenate([np.broadcast_to(e.maximum, e.shape).ravel() for e in entries])
        key = control.FLAT_OBSERVATION_KEY
        return collections.OrderedDict(
            {key: specs.BoundedArray(low.shape, np.float64, low, high, name=key)})

    def _observation(self) -> collections.OrderedDict:
        observation = self._batch.core.observation_of(0)
        return control.flatten_observation(observation) if self._flat_observation else observation
