"""MuJoCo's mj_step for the kernels, and the kernel cache kept in step with the sources."""

import pickle

import mujoco
import numpy as np
import pytest
from numba import njit

from usv_mujoco.vessel.native import (
    Specialized,
    address,
    kernel_record,
    mj_step,
    mujoco_timers,
    refresh_cache,
)


@njit
def _steps(model_address, data_address, n):
    for _ in range(n):
        mj_step(model_address, data_address)


def _stepped_time(model, data) -> float:
    """MuJoCo's timer of ``mj_step`` after 20 more steps (s)."""
    for _ in range(20):
        mujoco.mj_step(model, data)
    return data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration


def test_mujocos_stage_timers_are_off_and_switch_on_and_off_again():
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint type='slide'/>"
                                           "<geom size='0.1' mass='1'/></body></worldbody>"
                                           "</mujoco>")
    data = mujoco.MjData(model)
    assert _stepped_time(model, data) == 0.0
    try:
        mujoco_timers(True)
        assert _stepped_time(model, data) > 0.0
    finally:
        mujoco_timers(False)
    timed = _stepped_time(model, data)
    assert _stepped_time(model, data) == timed
    clock = [0.0]

    def users_clock() -> float:
        clock[0] += 1.0
        return clock[0]

    mujoco.set_mjcb_time(users_clock)
    try:
        mujoco_timers(False)  # leaves the user's clock in place
        assert mujoco.get_mjcb_time() is users_clock and _stepped_time(model, data) > timed
    finally:
        mujoco.set_mjcb_time(None)
        mujoco_timers(False)
    before = _stepped_time(model, data)
    assert _stepped_time(model, data) == before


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


_PAIR = np.dtype([("gain", "f8"), ("offset", "f8")])


@njit(cache=False)
def _affine(record, values) -> float:
    total = 0.0
    for value in values:
        total += record[0].gain * value + record[0].offset
    return total


def test_a_kernel_record_is_filled_by_name_and_read_only():
    record = kernel_record(_PAIR, offset=1.5, gain=2.0)
    assert record.shape == (1,) and record[0]["gain"] == 2.0 and record[0]["offset"] == 1.5
    assert not record.flags.writeable
    with pytest.raises(ValueError, match=r"missing \['gain', 'offset'\], unknown \['gian'\]"):
        kernel_record(_PAIR, gian=2.0)
    with pytest.raises(ValueError, match=r"missing \['offset'\], unknown \[\]"):
        kernel_record(_PAIR, gain=2.0)


def test_a_specialized_kernel_gives_the_kernels_results_and_copies_untyped():
    call = Specialized(_affine)
    record, values = kernel_record(_PAIR, gain=3.0, offset=-1.0), np.arange(4.0)
    assert call(record, values) == _affine(record, values) == 14.0  # the first call types
    assert call(record, values + 1.0) == _affine(record, values + 1.0)  # the held entry
    twin = pickle.loads(pickle.dumps(call))
    writable = np.zeros(1, _PAIR)  # another type (writeable): the twin types anew
    writable[0] = (1.0, 0.0)
    assert twin(writable, values) == 6.0
