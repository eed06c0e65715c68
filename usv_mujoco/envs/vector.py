"""A native Gymnasium vector environment on the suite's batch: N environments in one model.

``gymnasium.make_vec("USV/PathPlanning-v0", num_envs=N)`` (the ids' default
``vectorization_mode="vector_entry_point"``) gives a `USVVectorEnv`; ``"sync"`` gives
Gymnasium's ``SyncVectorEnv`` of N ``gymnasium.make`` environments instead, which it matches
step for step (observations to 1e-9, the batch's rounding; the rest exactly).
"""

from __future__ import annotations

import math
from typing import Any

# First: without gymnasium it raises the ImportError that names the extra to install.
from usv_mujoco.envs import registration

# isort: split
import dm_env
import numpy as np
from gymnasium import error as gym_error
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from usv_mujoco import suite
from usv_mujoco.envs.gym_env import DOMAIN, check_task_kwargs, task_seed
from usv_mujoco.envs.info import vector_info
from usv_mujoco.envs.spaces import FlatObservation, action_space
from usv_mujoco.suite import constants
from usv_mujoco.suite.batch import is_seed

_FIRST = int(dm_env.StepType.FIRST)


def batch_task_kwargs(task_kwargs: dict[str, Any],
                      max_episode_steps: int | None) -> dict[str, Any]:
    """The batch's task kwargs: ``task_kwargs`` checked, with the time limit that ends each
    episode after exactly ``max_episode_steps`` steps (None: never), as ``TimeLimit`` would."""
    if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int)
            or max_episode_steps < 1):
        raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got "
                         f"{max_episode_steps!r}")
    # The batch ends an episode after time_limit / 0.2 s steps, a float; half a step short of
    # N steps it ends them after exactly N, whatever the rounding.
    time_limit = (math.inf if max_episode_steps is None
                  else (max_episode_steps - 0.5) * constants.CONTROL_TIMESTEP_S)
    return {**check_task_kwargs(task_kwargs), "time_limit": time_limit}


class USVVectorEnv(VectorEnv):
    """N environments of a suite task stepped together (`usv_mujoco.suite.load_batch`).

    ``USVVectorEnv(task_name, num_envs, *, max_episode_steps=300, observation="raw",
    render_mode=None, threads=None, **task_kwargs)``; `gymnasium.make_vec` passes the spec's
    ``max_episode_steps`` and its own keyword arguments. ``threads``: the batch's (the
    sub-batches stepped concurrently; None: the cores this process may use).

    | item             | description                                                          |
    |------------------|----------------------------------------------------------------------|
    | Spaces           | ``single_observation_space`` / ``single_action_space``: those of     |
    |                  | `USVGymEnv` (same ``observation`` option); ``observation_space`` (N, |
    |                  | D) and ``action_space`` ``MultiDiscrete([5] * N)``: batched          |
    | reset(seed=s)    | sub-environment i is seeded s + i (a list: one seed or None each),   |
    |                  | as ``SyncVectorEnv`` seeds ``gymnasium.make`` environments           |
    | step(actions)    | (N,) actions; arrays (N,) of rewards, terminations, truncations      |
    |                  | (as `USVGymEnv` under ``TimeLimit``); bad actions raise ValueError   |
    |                  | naming the accepted values and change nothing                        |
    | Autoreset        | ``metadata["autoreset_mode"]`` is ``AutoresetMode.NEXT_STEP``: the   |
    |                  | step after an episode ends resets that environment, ignores its      |
    |                  | action and returns the new episode's first observation, reward 0,    |
    |                  | terminated and truncated False and the reset's info                  |
    | Info             | Gymnasium's vector form of `usv_mujoco.envs.info`: each key an array |
    |                  | (N,) (``is_success`` bool, ...), ``_key`` its mask, all True         |
    | Rendering        | none (the batch's model has no visuals): render one `USVGymEnv`,     |
    |                  | or make ``vectorization_mode="sync"`` with ``render_mode``           |
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task_name: str,
        num_envs: int,
        *,
        max_episode_steps: int | None = registration.MAX_EPISODE_STEPS,
        observation: str = "raw",
        render_mode: str | None = None,
        threads: int | None = None,
        **task_kwargs: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: [None] (the batch's "
                             f"model has no visuals; vectorization_mode='sync' renders)")
        self.task_name = task_name
        self.max_episode_steps = max_episode_steps
        self._batch = suite.load_batch(DOMAIN, task_name, num_envs,
                                       task_kwargs=batch_task_kwargs(task_kwargs,
                                                                     max_episode_steps),
                                       threads=threads)
        self.num_envs = self._batch.num_envs
        core = self._batch.core
        self._flat = FlatObservation(observation, self._batch.observation_spec(), core.spec)
        self.single_observation_space = self._flat.space
        self.single_action_space = action_space(self._batch.action_mode)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._needs_reset = True

    @property
    def observation(self) -> str:
        """The observation option: ``"raw"`` or ``"scaled"``."""
        return self._flat.kind

    @property
    def batch(self) -> suite.BatchEnvironment:
        """The wrapped `usv_mujoco.suite.BatchEnvironment`."""
        return self._batch

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode in every environment; ``seed`` s seeds environment i with s + i."""
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; valid: none (every "
                             f"environment resets)")
        seeds = self._seeds(seed)
        for random, env_seed in zip(self._batch.random, seeds, strict=True):
            if env_seed is not None:
                random.seed(task_seed(seeding.np_random(env_seed)[0]))
        timestep = self._batch.reset()
        self._elapsed[:] = 0
        self._needs_reset = False
        return self._flat.batch(timestep.observation), vector_info(self._batch.core)

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every environment with its action (ignored where it autoresets)."""
        if self._needs_reset:
            raise gym_error.ResetNeeded("call reset() before step()")
        values = np.asarray(actions)
        if self._batch.action_mode == "course" and values.shape == (self.num_envs, 1):
            values = values[:, 0]
        timestep = self._batch.step(values)  # ValueError naming what it accepts, nothing changed
        first = timestep.step_type == _FIRST
        self._elapsed = np.where(first, 0, self._elapsed + 1)
        terminated = self._batch.core.terminal.copy()  # False where an episode just began
        truncated = (np.zeros(self.num_envs, dtype=bool) if self.max_episode_steps is None
                     else self._elapsed >= self.max_episode_steps)
        return (self._flat.batch(timestep.observation), timestep.reward.astype(np.float64),
                terminated, truncated, vector_info(self._batch.core))

    def render(self) -> None:
        """Not available: the batch's model carries no visuals."""
        raise NotImplementedError("USVVectorEnv does not render (the batch's model has no "
                                  "visuals); render a USVGymEnv or a SyncVectorEnv of them")

    def close_extras(self, **kwargs: Any) -> None:
        self._batch.close()

    def _seeds(self, seed) -> list[int | None]:
        """Each environment's seed; the whole argument is checked before any is reseeded.

        Gymnasium's rule (`is_seed` without an upper bound: its seeding hashes any integer >= 0
        down to the task's seed), so integers are Python's or numpy's, booleans are not.
        """
        if seed is None:
            return [None] * self.num_envs
        if is_seed(seed, high=None):
            return [int(seed) + i for i in range(self.num_envs)]
        accepted = (f"seed must be None, an integer >= 0 (environment i is seeded seed + i) or "
                    f"a list of integers >= 0 or None, one per environment: num_envs="
                    f"{self.num_envs} seeds")
        if not isinstance(seed, list | tuple | np.ndarray):
            raise ValueError(f"{accepted}, got {seed!r}")
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"{accepted}, got {len(seeds)}")
        bad = next((i for i, s in enumerate(seeds)
                    if s is not None and not is_seed(s, high=None)), None)
        if bad is not None:
            raise ValueError(f"{accepted}, got {seeds[bad]!r} for environment {bad}")
        return [None if s is None else int(s) for s in seeds]
