"""usv-mujoco: a physics-faithful MuJoCo simulator and RL suite for USV path planning.

Layers, top down (imports only point down; `lint-imports` checks it): ``cli``, ``experiments``,
``planners`` / ``render`` / ``envs``, ``suite``, ``world`` / ``vessel``, ``io``. The manual's
"Extending" page (``docs/development/extending.md``) says which file to open for each kind of
change.
"""

from typing import Any

from usv_mujoco.vessel.params import VesselParams, replace

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """`simulate` and `Trajectory` on first use: importing the package (and the Gymnasium ids of
    `usv_mujoco.gym`) then loads neither MuJoCo nor the compiled kernels."""
    if name in ("simulate", "Trajectory"):
        from usv_mujoco.vessel import simulate as module

        return getattr(module, name)
    raise AttributeError(f"module 'usv_mujoco' has no attribute {name!r}")


__all__ = ["Trajectory", "VesselParams", "__version__", "replace", "simulate"]
