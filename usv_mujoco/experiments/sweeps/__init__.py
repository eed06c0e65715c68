"""Parameter sweeps: robustness of the methods to model error, and maneuvering figures.

Modules: ``axes`` (parsing axes into points), ``spec`` (`SweepSpec`), ``jobs`` (computing one
point), ``run`` (`run_sweep`: resuming through pieces, backends, outputs), ``records`` (a
point and its result as records, JSON only in its file), ``tables`` (tidy rows, CSV), ``plots``
(the figure). The command is ``usv-mujoco sweep`` (`usv_mujoco.cli.sweep`).
"""

from usv_mujoco.experiments.sweeps.axes import Axis, Point, axis_paths, expand
from usv_mujoco.experiments.sweeps.run import SweepResult, run_sweep
from usv_mujoco.experiments.sweeps.spec import STUDIES, SweepSpec
from usv_mujoco.experiments.sweeps.tables import format_table, result_rows

__all__ = ["STUDIES", "Axis", "Point", "SweepResult", "SweepSpec", "axis_paths", "expand",
           "format_table", "result_rows", "run_sweep"]
