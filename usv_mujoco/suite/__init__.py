"""The USV scenes as a dm_control-style suite: ``load("usv", "path_planning")``.

Mirrors `dm_control.suite`: domains are modules with a ``SUITE`` of tagged task factories;
`load` builds a `dm_control.rl.control.Environment`, `load_batch` a `BatchEnvironment` of N of
them stepped together.
"""

from __future__ import annotations

import warnings

# dm_control probes GLFW on import and warns when there is no display; the suite renders
# through EGL/OSMesa when it renders at all, so the warning is noise on a headless machine.
warnings.filterwarnings("ignore", message=".*DISPLAY environment variable is missing")

from dm_control.rl import control  # noqa: E402

from usv_mujoco.suite import usv  # noqa: E402
from usv_mujoco.suite.batch import BatchEnvironment  # noqa: E402

_DOMAINS = {"usv": usv}


def _tasks(tag: str | None) -> tuple[tuple[str, str], ...]:
    out = []
    for domain_name in sorted(_DOMAINS):
        tasks = _DOMAINS[domain_name].SUITE
        tasks = tasks if tag is None else tasks.tagged(tag)
        out.extend((domain_name, task_name) for task_name in tasks)
    return tuple(out)


ALL_TASKS = _tasks(None)
"""Every (domain, task) pair."""
PAPER = _tasks("paper")
"""The paper's three scenes."""
BEYOND_PAPER = _tasks("beyond_paper")
"""Harder variants: ocean current, noisy sensing."""
SUB_TARGET = _tasks("sub_target")
"""The two sub-target scenes the sub-agents train in."""
MAIN = _tasks("main")
"""Main-scene tasks: path planning and its variants."""
BENCHMARKING = _tasks("benchmarking")
"""The tasks to report an agent on, as dm_control's ``BENCHMARKING``: the main scene and its
harder variants."""
EXTRA = tuple(sorted(set(ALL_TASKS) - set(BENCHMARKING)))
"""Every other task (the sub-target scenes), as dm_control's ``EXTRA``."""
TASKS_BY_DOMAIN = {d: tuple(t for dd, t in ALL_TASKS if dd == d) for d in _DOMAINS}


def _domain(domain_name: str, task_name: str):
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {sorted(_DOMAINS)}")
    domain = _DOMAINS[domain_name]
    if task_name not in domain.SUITE:
        raise ValueError(
            f"unknown task {task_name!r} in domain {domain_name!r}; valid tasks: "
            f"{list(domain.SUITE)}"
        )
    return domain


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
    ``"kalman"``), ``terminate_on_collision``, ``action_mode``, ``time_limit`` (s).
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
) -> BatchEnvironment:
    """``num_envs`` environments of ``domain_name``/``task_name`` stepped together.

    Environment i behaves as ``load(domain_name, task_name, task_kwargs={"random": seeds[i],
    ...})`` (see `usv_mujoco.suite.batch`). ``seeds``: N integers, one integer s (s, s + 1,
    ...), or None; ``task_kwargs``: those of `load` but ``random``.
    """
    domain = _domain(domain_name, task_name)
    kwargs = dict(task_kwargs or {})
    _check_kwargs(kwargs, domain.BATCH_TASK_KWARGS, "task_kwargs for a batch")
    return domain.load_batch(task_name, num_envs, seeds, **kwargs)


__all__ = [
    "ALL_TASKS", "BENCHMARKING", "BEYOND_PAPER", "EXTRA", "MAIN", "PAPER", "SUB_TARGET",
    "TASKS_BY_DOMAIN", "BatchEnvironment", "load", "load_batch",
]
