"""Stable-Baselines3 on the native batch: `BatchVecEnv`, an SB3 ``VecEnv`` of N environments
in one MuJoCo model (`usv_mujoco.suite.load_batch`), and `make_batch_vec_env`, called as SB3's
``make_vec_env`` is.

SB3's algorithms take only its own ``VecEnv``s, so without this an SB3 user steps
``DummyVecEnv`` or ``SubprocVecEnv`` of single environments and never reaches the batch's
speed (``python benchmarks/sb3.py``). Needs the optional extra: ``pip install
usv-mujoco[sb3]``. Importing it loads SB3 and, with SB3, torch (its ``VecEnv`` lives in a
package that imports its torch learners); nothing else in `usv_mujoco.envs` imports it.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Iterable
from typing import Any

# First: without gymnasium it raises the ImportError that names the extra to install.
from usv_mujoco.envs import registration

# isort: split
try:
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor
except ImportError as _err:  # tests/test_sb3.py hides stable_baselines3 to check this message
    raise ImportError(
        "usv_mujoco.envs.sb3 needs stable-baselines3; install it with: pip install "
        "usv-mujoco[sb3]"
    ) from _err

# isort: split
import dm_env
import gymnasium
import numpy as np
from gymnasium import error as gym_error
from gymnasium.utils import seeding

from usv_mujoco import suite
from usv_mujoco.envs.gym_env import DOMAIN, USVGymEnv, task_seed
from usv_mujoco.envs.info import info_arrays
from usv_mujoco.envs.spaces import FlatObservation, action_space
from usv_mujoco.envs.vector import batch_task_kwargs

_LAST = int(dm_env.StepType.LAST)
SHARED_ATTRIBUTES = ("action_space", "max_episode_steps", "metadata", "observation",
                     "observation_space", "render_mode", "spec", "task_name")
"""What `BatchVecEnv.get_attr` answers: one value, the same for every environment."""
LAYOUT_METHODS = ("observation_shapes", "observation_slices", "unflatten_observation")
"""`USVGymEnv`'s methods that `BatchVecEnv.env_method` calls, besides ``render``."""


class BatchVecEnv(VecEnv):
    """N environments of a ``USV/...`` id as one SB3 ``VecEnv``, stepped in one batch call.

    ``BatchVecEnv(env_id, num_envs, *, render_env=0, threads=None, **env_kwargs)``
    (``threads``: the batch's, `usv_mujoco.suite.load_batch`): ``env_id`` is any of the
    registered ids (module-qualified too, ``"usv_mujoco.gym:USV/PathPlanning-v0"``); the
    ``env_kwargs`` are `gymnasium.make`'s for that id (``observation``, ``max_episode_steps``,
    ``render_mode``, ``width``, ``height``, the task kwargs). Sub-environment i behaves as
    ``DummyVecEnv`` of ``gymnasium.make(env_id, **env_kwargs)`` environments with the same
    ``seed()``: step for step, observations to 1e-9 (the batch's rounding), the rest exactly.

    | item               | description                                                       |
    |--------------------|-------------------------------------------------------------------|
    | Spaces             | ``observation_space`` / ``action_space``: one environment's, as   |
    |                    | SB3 has them (``Discrete(5)``; ``Box`` float64 raw or float32     |
    |                    | for ``observation="scaled"`` and the ``Scaled`` ids)              |
    | seed(s), reset()   | ``seed(s)`` seeds environment i with s + i at the next            |
    |                    | ``reset()``, as SB3 seeds ``DummyVecEnv``; ``reset()`` returns    |
    |                    | (N, D) observations, its infos are in ``reset_infos``;            |
    |                    | ``set_options`` takes none (ValueError)                           |
    | step(actions)      | (N,) actions; observations (N, D), rewards float32 (N,), dones    |
    |                    | bool (N,): terminated (the task) or truncated (after              |
    |                    | ``max_episode_steps``, default 300); bad actions raise ValueError |
    | Auto-reset         | SB3's: a done environment restarts in the same step; its returned |
    |                    | observation is the new episode's, the last one is in              |
    |                    | ``infos[i]["terminal_observation"]``, the reset's info in         |
    |                    | ``reset_infos[i]``; unseeded restarts continue each environment's |
    |                    | random stream                                                     |
    | Infos              | a list of N dicts of `USVGymEnv`'s flat info (``is_success``,     |
    |                    | ...), with ``TimeLimit.truncated`` (truncated and not terminated) |
    | get_attr(name)     | the shared settings `SHARED_ATTRIBUTES`, one value per index;     |
    |                    | others raise AttributeError (SB3's ``has_attr`` relies on it)     |
    | set_attr           | none: the environments share one model, whose settings are fixed  |
    |                    | when it is built (ValueError; pass them to the constructor)       |
    | env_method(name)   | `LAYOUT_METHODS` for any index; ``render`` for ``render_env``     |
    | env_is_wrapped     | False: no Gymnasium wrappers (the time limit is built in)         |
    | Rendering          | ``render_mode="rgb_array"``: ``render()`` is environment          |
    |                    | ``render_env``'s frame, from a single `USVGymEnv` twin seeded and |
    |                    | stepped as it is (the batch's model has no visuals; the twin      |
    |                    | costs one single-environment step per step)                       |
    | close()            | frees the batch and the twin's renderer                           |
    """

    def __init__(self, env_id: str, num_envs: int, *, render_env: int = 0,
                 threads: int | None = None, **env_kwargs: Any) -> None:
        self.spec = resolve_spec(env_id, env_kwargs)
        kwargs = dict(self.spec.kwargs)
        self.task_name: str = kwargs.pop("task_name")
        self.max_episode_steps: int | None = self.spec.max_episode_steps
        self.render_mode: str | None = kwargs.pop("render_mode", None)
        width, height = kwargs.pop("width", 480), kwargs.pop("height", 480)
        self.observation: str = kwargs.pop("observation", "raw")
        self._batch = suite.load_batch(DOMAIN, self.task_name, num_envs,
                                       task_kwargs=batch_task_kwargs(kwargs,
                                                                     self.max_episode_steps),
                                       threads=threads)
        self._flat = FlatObservation(self.observation, self._batch.observation_spec(),
                                     self._batch.core.spec)
        self._twin = self._render_twin(render_env, num_envs, width, height, kwargs)
        self.render_env = render_env
        self._course = self._batch.action_mode == "course"
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._actions: np.ndarray | None = None
        self._needs_reset = True
        super().__init__(num_envs, self._flat.space, action_space(self._batch.action_mode))
        self.metadata = dict(USVGymEnv.metadata)

    def _render_twin(self, render_env: int, num_envs: int, width: int, height: int,
                     task_kwargs: dict[str, Any]) -> USVGymEnv | None:
        """The single environment that renders ``render_env``, or None without a render mode."""
        if self.render_mode not in (None, "rgb_array"):
            raise ValueError(f"unknown render_mode {self.render_mode!r}; valid: [None, "
                             f"'rgb_array']")
        if isinstance(render_env, bool) or not isinstance(render_env, int) or not (
                0 <= render_env < num_envs):
            raise ValueError(f"render_env must be an environment index in [0, {num_envs}), "
                             f"got {render_env!r}")
        if self.render_mode is None:
            return None
        return USVGymEnv(self.task_name, self.render_mode, width=width, height=height,
                         observation=self.observation, **task_kwargs)

    @property
    def batch(self) -> suite.BatchEnvironment:
        """The wrapped `usv_mujoco.suite.BatchEnvironment`."""
        return self._batch

    # -- SB3's VecEnv --------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Start an episode everywhere, seeding environment i with ``seed()``'s i-th seed."""
        if any(self._options):
            raise ValueError(f"unknown reset options {self._options}; valid: none (every "
                             f"environment resets)")
        for random, seed in zip(self._batch.random, self._seeds, strict=True):
            if seed is not None:
                random.seed(task_seed(seeding.np_random(seed)[0]))
        timestep = self._batch.reset()
        if self._twin is not None:
            self._twin.reset(seed=self._seeds[self.render_env])
        self._elapsed[:] = 0
        self._needs_reset = False
        self.reset_infos = self._infos()
        self._reset_seeds()
        self._reset_options()
        return self._flat.batch(timestep.observation)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every environment; restart those that are done, SB3's way."""
        if self._needs_reset:
            raise gym_error.ResetNeeded("call reset() before step()")
        if self._actions is None:
            raise ValueError("call step_async(actions) before each step_wait() (or step(), "
                             "which calls both)")
        given, self._actions = self._actions, None
        actions = (given[:, 0] if self._course and given.shape == (self.num_envs, 1)
                   else given)
        timestep = self._batch.step(actions)  # ValueError naming what it accepts, nothing changed
        if self._twin is not None:
            self._twin.step(given[self.render_env])
        terminated = self._batch.core.terminal.copy()
        self._elapsed += 1
        truncated = (np.zeros(self.num_envs, dtype=bool) if self.max_episode_steps is None
                     else self._elapsed >= self.max_episode_steps)
        dones = timestep.step_type == _LAST  # terminated | truncated, as the batch's time limit
        observations = self._flat.batch(timestep.observation)
        infos = self._infos(truncated=truncated & ~terminated)
        if dones.any():
            self._restart(np.flatnonzero(dones), observations, infos)
        return observations, timestep.reward.astype(np.float32), dones, infos

    def _restart(self, ids: np.ndarray, observations: np.ndarray,
                 infos: list[dict[str, Any]]) -> None:
        """Start new episodes in ``ids``, writing their first observations in place (the
        batch's own `reset` of them: its next step would restart them the same way)."""
        for i in ids:
            infos[i]["terminal_observation"] = observations[i].copy()
        observations[ids] = self._flat.batch(self._batch.reset(env_ids=ids).observation)
        self._elapsed[ids] = 0
        for i, info in zip(ids.tolist(), self._infos(ids), strict=True):
            self.reset_infos[i] = info
        if self._twin is not None and self.render_env in ids:
            self._twin.reset()

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed environment i with ``seed + i`` at the next `reset` (None: a random ``seed``),
        as SB3's ``VecEnv.seed`` does; a seed that is not an integer >= 0 (Python's or
        numpy's, not a boolean) is refused now, not at that reset."""
        if seed is not None and (isinstance(seed, bool | np.bool_)
                                 or not isinstance(seed, int | np.integer) or seed < 0):
            raise ValueError(f"seed must be None or an integer >= 0 (environment i is seeded "
                             f"seed + i), got {seed!r}")
        return super().seed(None if seed is None else int(seed))

    def close(self) -> None:
        if self._twin is not None:
            self._twin.close()
        self._batch.close()
        self._needs_reset = True

    def get_images(self) -> list[np.ndarray]:
        """Environment ``render_env``'s frame, alone (the one environment that renders)."""
        if self._twin is None:
            raise ValueError("BatchVecEnv renders only with render_mode='rgb_array', got "
                             "render_mode=None")
        return [self._twin.render()]

    # -- attributes and methods ----------------------------------------------------------------
    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The shared setting ``attr_name`` (`SHARED_ATTRIBUTES`), once per index."""
        if attr_name not in SHARED_ATTRIBUTES:
            raise AttributeError(f"BatchVecEnv has no per-environment attribute {attr_name!r}; "
                                 f"valid: {list(SHARED_ATTRIBUTES)}")
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise ValueError(f"cannot set {attr_name!r}: the batch's environments share one model, "
                         f"whose settings are fixed when it is built; valid: none (pass them "
                         f"to BatchVecEnv or make_batch_vec_env's env_kwargs)")

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        """`LAYOUT_METHODS` of any environment, or ``render`` of environment ``render_env``."""
        ids = self._indices(indices)
        if method_name == "render" and ids == [self.render_env]:
            return self.get_images()
        if method_name not in LAYOUT_METHODS:
            raise AttributeError(
                f"BatchVecEnv has no per-environment method {method_name!r}; valid: "
                f"{list(LAYOUT_METHODS)} and 'render' with indices=[{self.render_env}] "
                f"(render_env)")
        layout = {"observation_shapes": lambda: dict(self._flat.shapes),
                  "observation_slices": lambda: dict(self._flat.slices),
                  "unflatten_observation": self._flat.unflatten}[method_name]
        return [layout(*method_args, **method_kwargs) for _ in ids]

    def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper],
                       indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: int | Iterable[int] | None) -> list[int]:
        """The environment indices ``indices`` names: None (all), an index, or an iterable of
        indices (integers, not booleans); ValueError naming the accepted ones otherwise."""
        def is_index(value: Any) -> bool:
            return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)

        accepted = (f"indices must be None (every environment), an index or a list of indices "
                    f"in 0..{self.num_envs - 1}")
        if is_index(indices):
            indices = int(indices)
        elif indices is not None:
            if isinstance(indices, str | bytes) or not isinstance(indices, Iterable):
                raise ValueError(f"{accepted}, got {indices!r}")
            indices = list(indices)
            if not all(map(is_index, indices)):
                raise ValueError(f"{accepted}, got {indices!r}")
        ids = [int(i) for i in self._get_indices(indices)]
        bad = [i for i in ids if not 0 <= i < self.num_envs]
        if bad:
            raise ValueError(f"indices {bad} out of range; valid: 0..{self.num_envs - 1}")
        return ids

    def _infos(self, ids: np.ndarray | None = None, *,
               truncated: np.ndarray | None = None) -> list[dict[str, Any]]:
        """The info of each environment in ``ids`` (None: every one) as `USVGymEnv` gives it
        (plain Python values), with ``TimeLimit.truncated`` from ``truncated`` (N,) when given.
        Built a column at a time: a dict per environment is most of the cost."""
        arrays = info_arrays(self._batch.core)
        if truncated is not None:
            arrays["TimeLimit.truncated"] = truncated
        columns = [values.tolist() if ids is None else values[ids].tolist()
                   for values in arrays.values()]
        rows = zip(*columns, strict=True)
        return list(map(dict, map(zip, itertools.repeat(tuple(arrays)), rows)))


def resolve_spec(env_id: str, env_kwargs: dict[str, Any]) -> gymnasium.envs.registration.EnvSpec:
    """The spec ``gymnasium.make(env_id, **env_kwargs)`` would give: ValueError for ids that are
    not the package's."""
    name = env_id.split(":")[-1] if isinstance(env_id, str) else env_id
    valid = [*registration.ENV_IDS, *registration.SCALED_ENV_IDS]
    if name not in valid:
        raise ValueError(f"unknown env_id {env_id!r}; valid: {valid}")
    registration.register_envs()  # a no-op once `usv_mujoco.gym` has been imported
    spec = gymnasium.spec(name)
    kwargs = dict(env_kwargs)
    steps = kwargs.pop("max_episode_steps", spec.max_episode_steps)
    return dataclasses.replace(spec, kwargs={**spec.kwargs, **kwargs}, max_episode_steps=steps)


def make_batch_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    monitor_dir: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    monitor_kwargs: dict[str, Any] | None = None,
) -> VecMonitor:
    """`BatchVecEnv` as ``make_vec_env(env_id, n_envs, seed, monitor_dir=..., env_kwargs=...,
    monitor_kwargs=...)`` builds its ``DummyVecEnv``: monitored (one ``VecMonitor`` in place of
    a ``Monitor`` per environment, so ``ep_rew_mean`` is logged; ``monitor_dir`` gets
    ``monitor.csv``) and seeded (environment i with ``seed + i`` at the first reset, the action
    space with ``seed``). Unlike ``make_vec_env`` it does not render unless
    ``env_kwargs["render_mode"]`` asks (a twin environment would step beside the batch).
    """
    env = BatchVecEnv(env_id, n_envs, **(env_kwargs or {}))
    if seed is not None:
        env.action_space.seed(seed)
    filename = None
    if monitor_dir is not None:
        os.makedirs(monitor_dir, exist_ok=True)
        filename = os.path.join(monitor_dir, "monitor.csv")
    monitored = VecMonitor(env, filename=filename, **(monitor_kwargs or {}))
    monitored.seed(seed)
    return monitored


__all__ = ["LAYOUT_METHODS", "SHARED_ATTRIBUTES", "BatchVecEnv", "make_batch_vec_env"]
