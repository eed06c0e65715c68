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

Threads: the N environments are split into T consecutive sub-batches, each its own MuJoCo
model and data (``physics[k]``), stepped concurrently: sub-batch 0 on the calling thread, the
others on threads that wait and step in compiled code, without Python's lock (MuJoCo's
``mj_step`` included; `usv_mujoco.suite.handoff`). An environment's numbers do not depend on
the split, so every T gives the same bits.

A batch pickles and deep-copies into a twin that goes on exactly as the original would.
"""

from __future__ import annotations

import collections
import math
import numbers
import os
from collections.abc import Sequence

import dm_env
import numpy as np
from numba import njit

from usv_mujoco.suite import handoff
from usv_mujoco.suite.core import SceneCore
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.outcomes import EpisodeFlags
from usv_mujoco.suite.physics import ArenaPhysics, parts
from usv_mujoco.suite.task import action_spec, check_courses
from usv_mujoco.vessel.native import Specialized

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


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity on this platform (macOS, Windows)
        return os.cpu_count() or 1


def check_threads(threads, num_envs: int) -> int:
    """The threads T of a batch of ``num_envs``: ``threads`` (an integer in [1, num_envs]), or
    None for `available_cores` at most ``num_envs``; ValueError naming a bad value."""
    if threads is None:
        return min(available_cores(), num_envs)
    if isinstance(threads, bool | np.bool_) or not isinstance(threads, numbers.Integral) or not (
            1 <= threads <= num_envs):
        raise ValueError(f"threads must be None or an integer in [1, num_envs={num_envs}], got "
                         f"{threads!r}")
    return int(threads)


def split(num_envs: int, threads: int) -> list[int]:
    """The sizes of the T consecutive sub-batches of ``num_envs`` environments (the first
    num_envs % T one larger)."""
    size, larger = divmod(num_envs, threads)
    return [size + (k < larger) for k in range(threads)]


@njit(cache=True, nogil=True)
def step_outcomes(state, ids, restart, step_limit: float, reset_next, step_type, reward,
                  discount) -> None:
    """The step's dm_env outcomes of environments ``ids`` from their `core.ENV` records
    ``state``: ``step_type`` FIRST where it ``restart``-ed, LAST where its episode ended (a
    terminal step, or ``step_limit`` steps: 0 where an episode just began), else MID; its
    ``reward``; ``discount`` 0 at a terminal step within the limit, else 1. Marks in
    ``reset_next`` whether each restarts on the next step."""
    for j in range(len(ids)):
        record = state[ids[j]]
        limit = record.steps >= step_limit
        last = record.terminal or limit
        reset_next[ids[j]] = last
        step_type[j] = _FIRST if restart[j] else (_LAST if last else _MID)
        reward[j] = record.reward
        discount[j] = 0.0 if record.terminal and not limit else 1.0


class BatchEnvironment:
    """N environments of one task in T MuJoCo models, stepped with one call on T threads."""

    def __init__(self, core: SceneCore, physics: Sequence[ArenaPhysics],
                 random: Sequence[np.random.RandomState], *, action_mode: str,
                 time_limit_s: float, control_timestep_s: float) -> None:
        self.core = core
        self.physics = tuple(physics)
        """The physics of each sub-batch: consecutive environments, T in all."""
        self._parts = parts(self.physics)
        self.num_envs = core.envs
        self.threads = len(self.physics)
        """T: the sub-batches stepped concurrently."""
        self.random = tuple(random)
        """Each environment's random state: the scenes it draws, its sensor noise."""
        self.action_mode = action_mode
        self._crew: handoff.Crew | None = None
        physics_timestep = float(self.physics[0].model.ptr.opt.timestep)
        self.n_sub_steps = int(round(control_timestep_s / physics_timestep))
        if abs(self.n_sub_steps * physics_timestep - control_timestep_s) > 1e-9:
            raise ValueError(f"control timestep {control_timestep_s} s is not a multiple of the "
                             f"physics timestep {physics_timestep} s")
        self._step_limit = (math.inf if time_limit_s == math.inf
                            else time_limit_s / (physics_timestep * self.n_sub_steps))
        self._reset_next = np.ones(self.num_envs, dtype=bool)
        self._every = np.arange(self.num_envs)
        self._everyone = np.ones(self.num_envs, dtype=bool)
        self._outcomes = Specialized(step_outcomes)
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
        step_type, reward, discount = self._advance(actions, ids)
        return dm_env.TimeStep(step_type, reward, discount, self._observation(ids))

    def advance(self, actions, env_ids=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`step` without the observation, which `core` holds: the step types, rewards and
        discounts of environments ``env_ids`` (what the single environment reads, whose
        observation has no batch axis)."""
        return self._advance(actions, self._every if env_ids is None
                             else self._check_ids(env_ids))

    def _advance(self, actions, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        every = ids is self._every
        courses = check_courses(actions, self.action_mode, len(ids))
        restart = self._reset_next.copy() if every else self._reset_next[ids]
        restarting = np.count_nonzero(restart) > 0  # cheaper than .any() on a few envs
        if every:  # the kernels read no course of an environment that does not step
            active = ~restart if restarting else self._everyone
            wanted = courses
        else:
            active = np.zeros(self.num_envs, dtype=bool)
            active[ids[~restart]] = True
            wanted = self.core.courses.copy()
            wanted[ids] = courses
        if restarting or active is self._everyone or np.count_nonzero(active):
            self.core.step(wanted, self._parts, self.n_sub_steps, self.random, active,
                           self._threads(), ids[restart] if restarting else None)
        n = len(ids)
        step_type, reward, discount = np.empty(n, np.int64), np.empty(n), np.empty(n)
        self._outcomes(self.core.state, ids, restart, float(self._step_limit),
                       self._reset_next, step_type, reward, discount)
        return step_type, reward, discount

    def action_spec(self):
        """A single environment's action spec."""
        return self._action_spec

    def observation_spec(self) -> collections.OrderedDict:
        """A single environment's observation spec (entries gain a leading N axis)."""
        return self._observation_spec

    def close(self) -> None:
        """Stop the threads (a later step starts them anew); the models live in this
        process."""
        if self._crew is not None:
            self._crew.close()
            self._crew = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_crew": None}


    # -- per-environment records ---------------------------------------------------------------
    def flags(self, env: int) -> EpisodeFlags:
        """Environment ``env``'s episode flags and path statistics so far (kept at LAST)."""
        return self.core.episode_flags(env)

    def reward_terms(self, env: int) -> dict[str, float]:
        """Environment ``env``'s last reward by the case that applied."""
        return self.core.reward_terms(env)

    # -- internals -----------------------------------------------------------------------------
    def _threads(self) -> handoff.Crew | None:
        """The threads that step sub-batches 1 .. T - 1 (the caller's steps the first); None
        where there are none (T = 1, or no POSIX threads: the caller steps every sub-batch)."""
        if self._crew is None and self.threads > 1 and handoff.AVAILABLE:
            self._crew = handoff.Crew()
        return self._crew

    def _reset(self, envs: np.ndarray) -> None:
        if len(envs):
            self.core.reset(envs, self.random, self._parts)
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

