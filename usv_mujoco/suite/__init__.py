"""The USV scenes as a dm_control-style suite: ``load("usv", "path_planning")``.

Mirrors `dm_control.suite`: domains are modules with a ``SUITE`` of tagged task factories;
`load` builds a `dm_control.rl.control.Environment`.
"""

from __future__ import annotations

import warnings

# dm_control probes GLFW on import and warns when there is no display; the suite renders
# through EGL/OSMesa when it renders at all, so the warning is noise on a headless machine.
warnings.filterwarnings("ignore", message=".*DISPLAY environment variable is missing")

from dm_control.rl import control  # noqa: E402

from usv_mujoco.suite import usv  # noqa: E402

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
TASKS_BY_DOMAIN = {d: tuple(t for dd, t in ALL_TASKS if dd == d) for d in _DOMAINS}


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """An environment for ``domain_name``/``task_name``; unknown names list the valid ones.

    ``task_kwargs``: ``random`` (seed or RandomState), ``vessel`` (VesselParams), ``current``
    ((east, north) m/s), ``max_random_current`` (m/s), ``sensor_noise_std`` (m), ``tracker``
    (``"none"`` or ``"kalman"``), ``terminate_on_collision``, ``time_limit`` (s).
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {sorted(_DOMAINS)}")
    domain = _DOMAINS[domain_name]
    if task_name not in domain.SUITE:
        raise ValueError(
            f"unknown task {task_name!r} in domain {domain_name!r}; valid tasks: "
            f"{list(domain.SUITE)}"
        )
    kwargs = dict(task_kwargs or {})
    unknown = sorted(set(kwargs) - set(domain.TASK_KWARGS))
    if unknown:
        raise ValueError(
            f"unknown task_kwargs {unknown}; valid task_kwargs: {list(domain.TASK_KWARGS)}"
        )
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    return domain.SUITE[task_name](**kwargs)


__all__ = ["ALL_TASKS", "BEYOND_PAPER", "MAIN", "PAPER", "SUB_TARGET", "TASKS_BY_DOMAIN", "load"]
