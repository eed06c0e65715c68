"""usv-mujoco: a physics-faithful MuJoCo simulator and RL suite for USV path planning."""

from usv_mujoco.params import VesselParams, replace
from usv_mujoco.simulate import Trajectory, simulate

__version__ = "0.1.0"

__all__ = ["Trajectory", "VesselParams", "__version__", "replace", "simulate"]
