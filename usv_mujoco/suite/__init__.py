"""The USV scenes as a dm_control-style suite: ``load("usv", "path_planning")``.

Mirrors `dm_control.suite`: domains are modules with a ``SUITE`` of tagged task factories;
`load` builds a `dm_control.rl.control.Environment`, `load_batch` a `BatchEnvironment` of N of
them stepped together. The task lists come from `usv_mujoco.suite.task_table` (no simulator is
imported until an environment is made).
"""

from __future__ import annotations

import warnings

# dm_control probes GLFW on import and warns when there is no display; the suite renders
# through EGL/OSMesa when it renders at all, so the warning is noise on a headless machine.
warnings.filterwarnings("ignore", message=".*DISPLAY environment variable is missing")

from typing import TYPE_CHECKING, Any  # noqa: E402

from usv_mujoco.suite import task_table  # noqa: E402

if TYPE_CHECKING:
    from dm_control.rl import control

    from usv_mujoco.suite.batch import BatchEnvironment

_DOMAIN_NAMES = ("usv",)
"""The suite's domains; a domain is a module of this package with a ``SUITE``."""


def _tasks(tag: str | None) -> tuple[tuple[str, str], ...]:
    return tuple(("usv", name) for name in task_table.tagged(tag))


_TAGS = {
    "ALL_TASKS": None,
    "PAPER": "paper",
    "BEYOND_PAPER": "beyond_paper",
    "SUB_TARGET": "sub_target",
    "MAIN": "main",
    "BENCHMARKING": "benchmarking",
}
"""The suite's task lists, as dm_control's, read from the task table when asked: every
(domain, task) pair; the paper's three scenes; the harder variants (ocean current, noisy
sensing); the two sub-target scenes the sub-agents train in; the main-scene tasks; the tasks to
report an agent on (dm_control's ``BENCHMARKING``: the main scene and its harder variants).
``EXTRA`` is every other task (the sub-target scenes) and ``TASKS_BY_DOMAIN`` the tasks of each
domain."""


def _domain(domain_name: str, task_name: str):
    if domain_name not in _DOMAIN_NAMES:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: "
                         f"{sorted(_DOMAIN_NAMES)}")
    from usv_mujoco.suite import usv  # the simulator loads with the first environment

    if task_name not in usv.SUITE:
        raise ValueError(
            f"unknown task {task_name!r} in domain {domain_name!r}; valid tasks: "
            f"{list(usv.SUITE)}"
        )
    return usv


def __getattr__(name: str) -> Any:
    """The task lists (`_TAGS`) and `BatchEnvironment`, when asked: importing the suite's task
    lists loads no simulator, and a task added to the table is in them."""
    if name in _TAGS:
        return _tasks(_TAGS[name])
    if name == "EXTRA":
        return tuple(sorted(set(_tasks(None)) - set(_tasks("benchmarking"))))
    if name == "TASKS_BY_DOMAIN":
        return {d: tuple(t for dd, t in _tasks(None) if dd == d) for d in _DOMAIN_NAMES}
    if name == "BatchEnvironment":
        from usv_mujoco.suite.batch import BatchEnvironment

        return BatchEnvironment
    raise AttributeError(f"module 'usv_mujoco.suite' has no attribute {name!r}")


def _check_kwargs(kwargs: dict, valid: tuple[str, ...], name: str) -> None:
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise ValueError(f"unknown {name} {unknown}; valid {name}: {list(valid)}")


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    visualize_reward: bool = False,
) -> control.Environment:
    """An environment for ``domain_name``/``task_name``; unknown names list the valid ones.

    The arguments are dm_control's ``suite.load``'s. ``task_kwargs``: ``random`` (seed or
    RandomState), ``vessel`` (VesselParams), ``current`` ((east, north) m/s),
    ``max_random_current`` (m/s), ``sensor_noise_std`` (m), ``tracker`` (``"none"`` or
    ``"kalman"``), ``terminate_on_collision``, ``action_mode``, ``time_limit`` (s),
    ``profile`` (``"default"``, ``"paper"`` or `usv_mujoco.suite.scenes.Readings`: the
    scenes' readings of the paper's text), ``wind`` (`usv_mujoco.vessel.wind.WindField`),
    ``waves`` (`usv_mujoco.vessel.waves.SeaState`).
    ``environment_kwargs``: ``time_limit`` (s), ``control_timestep`` (the scenes' 0.2 s only),
    ``n_sub_steps`` (physics steps per control step), ``flat_observation`` (see
    `usv_mujoco.suite.environment`). ``visualize_reward``: rendered frames colour the hull by
    the step's reward case.
    """
    domain = _domain(domain_name, task_name)
    kwargs = dict(task_kwargs or {})
    _check_kwargs(kwargs, domain.TASK_KWARGS, "task_kwargs")
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    env = domain.SUITE[task_name](**kwargs)
    env.task.visualize_reward = visualize_reward
    return env


def load_batch(
    domain_name: str,
    task_name: str,
    num_envs: int,
    seeds=None,
    task_kwargs: dict | None = None,
    threads: int | None = None,
) -> BatchEnvironment:
    """``num_envs`` environments of ``domain_name``/``task_name`` stepped together.

    Environment i behaves as ``load(domain_name, task_name, task_kwargs={"random": seeds[i],
    ...})`` (see `usv_mujoco.suite.batch`). ``seeds``: N integers, one integer s (s, s + 1,
    ...), or None; ``task_kwargs``: those of `load` but ``random``; ``threads``: how many
    sub-batches step concurrently, an integer in [1, num_envs] (None: the cores this process
    may use, at most ``num_envs``); every value gives the same results.
    """
    domain = _domain(domain_name, task_name)
    kwargs = dict(task_kwargs or {})
    _check_kwargs(kwargs, domain.BATCH_TASK_KWARGS, "task_kwargs for a batch")
    return domain.load_batch(task_name, num_envs, seeds, threads, **kwargs)


__all__ = [
    "ALL_TASKS", "BENCHMARKING", "BEYOND_PAPER", "EXTRA", "MAIN", "PAPER", "SUB_TARGET",
    "TASKS_BY_DOMAIN", "BatchEnvironment", "load", "load_batch",
]
