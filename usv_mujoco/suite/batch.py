"""`BatchEnvironment`: N environments of one task stepped together, with dm_env's shapes.

``reset()`` and ``step(actions)`` return one `dm_env.TimeStep` whose ``step_type``, ``reward``
and ``discount`` are arrays (N,) and whose observation entries have a leading N axis;
``action_spec()`` and ``observation_spec()`` are a single environment's.

Autoreset: an environment whose last step ended its episode (``StepType.LAST``) starts a new
one on the next `step`, as `dm_control.rl.control.Environment` does on its own: that entry
reads ``FIRST`` with the new episode's first observation, and its action is ignored. Where a
single environment's ``FIRST`` has ``reward=None`` and ``discount=None``, the batch's arrays
hold 0.0 and 1.0.

One implementation: the single environment (`usv_mujoco.suite.environment.USVEnvironment`) is
a `BatchEnvironment` of one over its own arena, so environment i of a batch seeded ``seeds[i] =
s`` gives, action for action and across episode ends, the observations, rewards and discounts of
``suite.load("usv", task, task_kwargs={"random": s})``: the same compiled code on the same
numbers, whatever the batch size or slot (see `usv_mujoco.suite.arena` for what keeps MuJoCo's
side exact). Episode-ending rules, the 60 s limit (discount 1 at the limit, as dm_control) and
all randomness are per environment: each draws from its own ``numpy.random.RandomState``,
``random[i]``, in a single environment's order, so reseeding ``random[i]`` before an episode
starts chooses that episode's scene.

``step(actions, env_ids)`` steps only the environments ``env_ids`` (EnvPool's convention):
the others stay exactly as they are, and the returned arrays are those of ``env_ids``.

A batch pickles and deep-copies into a twin that goes on exactly as the original would.
"""

from __future__ import annotations

import collections
import math
import numbers
from collections.abc import Sequence

import dm_env
import numpy as np

from usv_mujoco.suite.core import SceneCore
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.outcomes import EpisodeFlags
from usv_mujoco.suite.physics import ArenaPhysics
from usv_mujoco.suite.task import action_spec, check_courses

_FIRST, _MID, _LAST = (int(t) for t in (dm_env.StepType.FIRST, dm_env.StepType.MID,
                                        dm_env.StepType.LAST))


SEED_MAX = 2**32 - 1
"""Largest seed: every environment seeds numpy's ``RandomState``, which takes 0 .. 2**32 - 1."""


def is_seed(value: object, high: int | None = SEED_MAX) -> bool:
    """Whether ``value`` is a seed: an integer (Python's or numpy's, not a boolean) from 0 to
    ``high`` (`SEED_MAX`; None: no bound, Gymnasium's rule, whose seeding hashes any size)."""
    return (isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)
            and 0 <= value and (high is None or value <= high))


def check_seed(value: object, name: str = "seed") -> int:
    """``value`` as an int if it is a seed (`is_seed`); else ValueError naming ``name``.

    The package's one seed rule and message: every entry point that takes a seed checks it here.
    """
    if not is_seed(value):
        raise ValueError(f"{name} must be an integer from 0 to {SEED_MAX} (2**32 - 1), got "
                         f"{value!r}")
    return int(value)


def check_seeds(seeds, num_envs: int) -> list[int | None]:
    """Per-environment seeds: ``seeds`` (a list, tuple or array of N integers), an integer s
    (s, s + 1, ...) or None; ValueError naming what is accepted."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or not (
            1 <= num_envs <= MAX_ENVS):
        raise ValueError(f"num_envs must be an integer in [1, {MAX_ENVS}], got {num_envs!r}")
    if seeds is None:
        return [None] * num_envs
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, bool):
        seeds = [int(seeds) + i for i in range(num_envs)]
    if not isinstance(seeds, list | tuple | np.ndarray):
        raise ValueError(f"seeds must be None, an integer, or a list, tuple or array of "
                         f"num_envs={num_envs} integers, got {type(seeds).__name__}")
    seeds = list(seeds)
    if len(seeds) != num_envs:
        raise ValueError(f"seeds must hold num_envs={num_envs} integers, got {len(seeds)}")
    return [check_seed(seed, f"seeds[{i}]") for i, seed in enumerate(seeds)]


MAX_ENVS = 65536
"""The most environments one batch holds (one MuJoCo model of 65,536 arenas is about 1 GB)."""


class BatchEnvironment:
    """N environments of one task in one MuJoCo model, stepped with one call."""

    def __init__(self, core: SceneCore, physics: ArenaPhysics,
                 random: Sequence[np.random.RandomState], *, action_mode: str,
                 time_limit_s: float, control_timestep_s: float) -> None:
        self.core, self.physics = core, physics
        self.num_envs = core.envs
        self.random = tuple(random)
        """Each environment's random state: the scenes it draws, its sensor noise."""
        self.action_mode = action_mode
        physics_timestep = float(physics.model.ptr.opt.timestep)
        self.n_sub_steps = int(round(control_timestep_s / physics_timestep))
        if abs(self.n_sub_steps * physics_timestep - control_timestep_s) > 1e-9:
            raise ValueError(f"control timestep {control_timestep_s} s is not a multiple of the "
                             f"physics timestep {physics_timestep} s")
        self._step_limit = (math.inf if time_limit_s == math.inf
                            else time_limit_s / (physics_timestep * self.n_sub_steps))
        self._reset_next = np.ones(self.num_envs, dtype=bool)
        self._every = np.arange(self.num_envs)
        self._everyone = np.ones(self.num_envs, dtype=bool)
        self._action_spec = action_spec(action_mode)
        self._observation_spec = observation_spec(core.spec.observations)

    # -- dm_env's interface --------------------------------------------------------------------
    def reset(self, env_ids=None) -> dm_env.TimeStep:
        """Start a new episode in environments ``env_ids`` (default every one); the others
        keep theirs."""
        ids = self._every if env_ids is None else self._check_ids(env_ids)
        self._reset(ids)
        n = len(ids)
        return dm_env.TimeStep(np.full(n, _FIRST, dtype=np.int64), np.zeros(n), np.ones(n),
                               self._observation(ids))

    def step(self, actions, env_ids=None) -> dm_env.TimeStep:
        """Step environments ``env_ids`` (default all) with ``actions`` (one per environment).

        An action array that does not fit raises ValueError and changes nothing.
        """
        ids = self._every if env_ids is None else self._check_ids(env_ids)
        courses = check_courses(actions, self.action_mode, len(ids))
        restart = self._reset_next[ids]
        if env_ids is None and not restart.any():
            active, wanted = self._everyone, courses
        else:
            self._reset(ids[restart])
            active = np.zeros(self.num_envs, dtype=bool)
            active[ids[~restart]] = True
            wanted = self.core.courses.copy()
            wanted[ids] = courses
        if active is self._everyone or active.any():
            self.core.step(wanted, self.physics, self.n_sub_steps, self.random, active)
        state = self.core.state
        terminal = state["terminal"][ids]  # False, and 0 steps, where an episode just began
        limit = state["steps"][ids] >= self._step_limit
        last = terminal | limit
        self._reset_next[ids] = last
        step_type = np.where(restart, _FIRST, np.where(last, _LAST, _MID))
        discount = np.where(terminal & ~limit, 0.0, 1.0)
        return dm_env.TimeStep(step_type, state["reward"][ids], discount, self._observation(ids))

    def action_spec(self):
        """A single environment's action spec."""
        return self._action_spec

    def observation_spec(self) -> collections.OrderedDict:
        """A single environment's observation spec (entries gain a leading N axis)."""
        return self._observation_spec

    def close(self) -> None:
        """Nothing to release: the model lives in this process."""


    # -- per-environment records ---------------------------------------------------------------
    def flags(self, env: int) -> EpisodeFlags:
        """Environment ``env``'s episode flags and path statistics so far (kept at LAST)."""
        return self.core.episode_flags(env)

    def reward_terms(self, env: int) -> dict[str, float]:
        """Environment ``env``'s last reward by the case that applied."""
        return self.core.reward_terms(env)

    # -- internals -----------------------------------------------------------------------------
    def _reset(self, envs: np.ndarray) -> None:
        if len(envs):
            self.core.reset(envs, [self.random[i] for i in envs], self.physics)
            self._reset_next[envs] = False

    def _observation(self, ids: np.ndarray) -> collections.OrderedDict:
        return self.core.observation(None if ids is self._every else ids)

    def _check_ids(self, env_ids) -> np.ndarray:
        ids = np.asarray(env_ids)
        if ids.ndim != 1 or not np.issubdtype(ids.dtype, np.integer) or len(ids) == 0:
            raise ValueError(f"env_ids must be a non-empty 1-D integer array, got {env_ids!r}")
        if ids.min() < 0 or ids.max() >= self.num_envs or len(np.unique(ids)) != len(ids):
            raise ValueError(f"env_ids must be distinct integers in [0, {self.num_envs}), got "
                             f"{ids.tolist()}")
        return ids.astype(np.int64)

