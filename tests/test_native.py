"""MuJoCo's mj_step for the kernels, and the kernel cache kept in step with the sources."""

import mujoco
import numpy as np
from numba import njit

from usv_mujoco.vessel.native import address, mj_step, refresh_cache


@njit
def _steps(model_address, data_address, n):
    for _ in range(n):
        mj_step(model_address, data_address)


def test_the_kernels_mj_step_is_mujocos():
    xml = ("<mujoco><option timestep='0.01'/><worldbody><body><joint type='slide'/>"
           "<geom size='0.1' mass='1'/></body></worldbody></mujoco>")
    model = mujoco.MjModel.from_xml_string(xml)
    ours, theirs = mujoco.MjData(model), mujoco.MjData(model)
    ours.qvel[0] = theirs.qvel[0] = 1.0
    _steps(address(model), address(ours), 50)
    for _ in range(50):
        mujoco.mj_step(model, theirs)
    np.testing.assert_array_equal(ours.qpos, theirs.qpos)
    assert ours.time == theirs.time


def test_an_edited_kernel_module_drops_the_cached_kernels(tmp_path):
    for layer in ("vessel", "world", "suite"):
        (tmp_path / layer / "__pycache__").mkdir(parents=True)
        (tmp_path / layer / "kernels.py").write_text("x = 1\n")
    index = tmp_path / "suite" / "__pycache__" / "core.step-1.py311.nbi"
    index.write_text("cached")
    refresh_cache(tmp_path)  # no stamp yet: whatever is cached may be stale
    assert not index.exists()
    index.write_text("cached")
    refresh_cache(tmp_path)  # nothing changed
    assert index.exists()
    (tmp_path / "world" / "kernels.py").write_text("x = 22\n")  # a callee in another module
    refresh_cache(tmp_path)
    assert not index.exists()
