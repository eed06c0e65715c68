"""usv-mujoco: a physics-faithful MuJoCo simulator and RL suite for USV path planning.

Layers, top down (imports only point down; `lint-imports` checks it): ``cli``, ``experiments``,
``planners`` / ``render`` / ``envs``, ``suite``, ``world`` / ``vessel``, ``io``. The README's
"Where things are" section says which file to open for each kind of change.
"""

from usv_mujoco.vessel.params import VesselParams, replace
from usv_mujoco.vessel.simulate import Trajectory, simulate

__version__ = "0.1.0"

__all__ = ["Trajectory", "VesselParams", "__version__", "replace", "simulate"]
