"""The MuJoCo coupling: its rigid-body terms are MuJoCo's own, and it lands on the step."""

import math

import mujoco
import numpy as np
import pytest

from usv_mujoco import VesselParams
from usv_mujoco.suite.physics import make_physics
from usv_mujoco.vessel.coupling import (
    CouplingHistory,
    DataArrays,
    Forcing,
    JointState,
    Surroundings,
    VesselDynamics,
    apply_forces,
    set_planar_state,
    substep_force,
)
from usv_mujoco.vessel.hydrodynamics import step_body_velocity
from usv_mujoco.vessel.model import build_model
from usv_mujoco.vessel.thrusters import ThrusterStates, midpoint_forces


@pytest.mark.parametrize("preset", ["paper", "otter"])
def test_rigid_body_inertia_and_bias_are_mujocos(preset):
    """With the CG off the joints' origin, M_q and qfrc_bias have the coupling's closed forms."""
    params = VesselParams.preset(preset)
    model = build_model(params)
    data = mujoco.MjData(model)
    dynamics = VesselDynamics(model, data, params)
    m, x_g = params.mass, params.cg_x
    rng = np.random.default_rng(0)
    for _ in range(20):
        psi, r = rng.uniform(-math.pi, math.pi), rng.normal()
        set_planar_state(data, dynamics.index, (rng.normal(), rng.normal(), psi),
                         tuple(rng.normal(size=2)) + (r,))
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        dof = dynamics.index.dof
        expected = np.array([[m, 0, -m * x_g * math.sin(psi)],
                             [0, m, m * x_g * math.cos(psi)],
                             [-m * x_g * math.sin(psi), m * x_g * math.cos(psi),
                              params.yaw_inertia_origin]])
        np.testing.assert_allclose(full[np.ix_(dof, dof)], expected, rtol=1e-9, atol=1e-12)
        bias = (-m * x_g * r * r * math.cos(psi), -m * x_g * r * r * math.sin(psi), 0.0)
        np.testing.assert_allclose(data.qfrc_bias[dof], bias, rtol=1e-9, atol=1e-12)


def test_one_mj_step_lands_on_the_hydrodynamic_step():
    params = VesselParams.preset("otter")
    model = build_model(params)
    data = mujoco.MjData(model)
    dynamics = VesselDynamics(model, data, params, current=(0.2, -0.1))
    set_planar_state(data, dynamics.index, (1.0, 2.0, 0.7), (2.0, 0.3, 0.25))
    dynamics.set_thrust_state(60.0, 100.0)
    dynamics.command_thrust(10.0, 119.682)
    mujoco.mj_forward(model, data)
    u, v, r = dynamics.body_velocity()
    law, dt = dynamics.thrusters, float(model.opt.timestep)
    half = law.half_decay(dt)
    act, ctrl = data.act.tolist(), data.ctrl.tolist()
    surge, moment = midpoint_forces(law.record[0], ThrusterStates(*act, *ctrl), half)
    # Right after the state was set, the midpoint estimate is the velocity itself.
    expected = step_body_velocity(dynamics.coefficients, (u, v, r), 0.7, (surge, 0.0, moment),
                                  (0.2, -0.1), dt, midpoint=(u, v, r))
    dynamics.step()
    assert dynamics.body_velocity() == pytest.approx(expected, rel=1e-12, abs=1e-13)
    assert data.userdata[dynamics.index.history].tolist() == [1.0, u, v, r]
    # The propellers' lag itself is MuJoCo's exact filter.
    decay = math.exp(-dt / law.time_constant_s)
    lagged = [c + (a - c) * decay for a, c in zip(act, ctrl, strict=True)]
    np.testing.assert_allclose(data.act, lagged)


def test_each_vessel_of_a_batch_model_gets_the_force_it_gets_alone():
    params = VesselParams.preset("otter")
    physics = make_physics(params, envs=6)
    data, index = physics.data.ptr, physics.index
    rng = np.random.default_rng(2)
    data.qpos[:] = rng.normal(size=data.qpos.shape)
    data.qvel[:] = rng.normal(size=data.qvel.shape)
    data.act[:] = rng.uniform(-90, 90, size=data.act.shape)
    data.ctrl[:] = rng.uniform(-120, 120, size=data.ctrl.shape)
    data.userdata[:] = rng.normal(size=data.userdata.shape)
    data.userdata[index.history[:, 0]] = rng.integers(0, 2, size=6)
    currents = rng.normal(scale=0.2, size=(6, 2))
    active = np.array([True, True, False, True, True, True])
    history = data.userdata.copy()
    forcing = physics.kernel_arguments().forcing
    hull, law, dt = forcing.hulls[0], forcing.thrusters[0], forcing.dt
    apply_forces(Forcing(forcing.hulls, forcing.thrusters, dt, index.slots()["vessel"], currents,
                         forcing.weather), DataArrays.of(data), active)
    half = math.exp(-0.5 * dt / law["time_constant"])
    for i in range(6):
        q, v, a, h = index.qpos[i], index.dof[i], index.actuators[i], index.history[i]
        if not active[i]:
            assert data.qfrc_applied[v].tolist() == [0.0] * 3
            np.testing.assert_array_equal(data.userdata[h], history[h])
            continue
        *alone, u, v_, r = substep_force(
            hull, law, dt, half, JointState(*data.qpos[q], *data.qvel[v]),
            ThrusterStates(*data.act[a], *data.ctrl[a]), CouplingHistory(*history[h]),
            Surroundings(tuple(currents[i]), forcing.weather, i))
        assert data.qfrc_applied[v].tolist() == alone
        assert data.userdata[h].tolist() == [1.0, u, v_, r]


def test_history_is_part_of_mjdata_and_reset_with_it():
    params = VesselParams.preset("paper")
    model = build_model(params)
    data = mujoco.MjData(model)
    dynamics = VesselDynamics(model, data, params)
    set_planar_state(data, dynamics.index, (0, 0, 0), (1.0, 0.2, 0.3))
    dynamics.step(3)
    copy = mujoco.MjData(model)
    mujoco.mj_copyData(copy, model, data)
    twin = VesselDynamics(model, copy, params)
    dynamics.step(5)
    twin.step(5)
    assert twin.body_velocity() == dynamics.body_velocity()
    mujoco.mj_resetData(model, data)
    assert data.userdata[dynamics.index.history].tolist() == [0.0] * 4
