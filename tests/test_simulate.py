"""`simulate` against theory: Fossen's 3-DOF model solved independently with scipy."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from usv_mujoco import VesselParams, simulate

PAPER = VesselParams.preset("paper")


def reference_ode(params, thrust, duration, t_eval, initial_velocity=(0, 0, 0), current=(0, 0)):
    """Fossen's 3-DOF equations with first-order thruster lag, written out from the docs."""
    m, iz = params.mass, params.yaw_inertia
    a_u, a_v, a_r = params.added_mass
    d_lin, d_quad = params.linear_damping, params.quadratic_damping
    lever, tc = params.thruster_lever_arm, params.thruster_time_constant
    lo, hi = -params.max_thrust_reverse, params.max_thrust_forward
    cmd = np.clip(np.asarray(thrust, dtype=float), lo, hi)
    m_rb = np.diag([m, m, iz])
    m_a = np.diag([a_u, a_v, a_r])
    vc_world = np.asarray(current, dtype=float)

    def rhs(_, s):
        x, y, psi, u, v, r, tp, ts = s
        c, sn = math.cos(psi), math.sin(psi)
        uc, vc = c * vc_world[0] + sn * vc_world[1], -sn * vc_world[0] + c * vc_world[1]
        ur, vr = u - uc, v - vc
        nu, nu_r = np.array([u, v, r]), np.array([ur, vr, r])
        c_rb = np.array([[0, 0, -m * v], [0, 0, m * u], [m * v, -m * u, 0]])
        c_a = np.array([[0, 0, -a_v * vr], [0, 0, a_u * ur], [a_v * vr, -a_u * ur, 0]])
        damping = np.array(d_lin) + np.array(d_quad) * np.abs(nu_r)
        tau = np.array([tp + ts, 0.0, lever * (ts - tp)])
        nu_c_dot = np.array([r * vc, -r * uc, 0.0])
        # M_RB nu_dot + M_A (nu_dot - nu_c_dot) + C_RB nu + C_A nu_r + D nu_r = tau
        rhs_force = tau - c_rb @ nu - c_a @ nu_r - damping * nu_r + m_a @ nu_c_dot
        nu_dot = np.linalg.solve(m_rb + m_a, rhs_force)
        return [
            c * u - sn * v, sn * u + c * v, r, *nu_dot, (cmd[0] - tp) / tc, (cmd[1] - ts) / tc
        ]

    s0 = [0, 0, 0, *initial_velocity, 0, 0]
    sol = solve_ivp(rhs, (0, duration), s0, t_eval=t_eval, rtol=1e-10, atol=1e-10,
                    method="DOP853")
    return sol.y


def test_surge_step_matches_ode():
    thrust = 0.6 * PAPER.max_thrust_forward
    traj = simulate(PAPER, (thrust, thrust), duration=15.0)
    m1 = PAPER.mass + PAPER.added_mass[0]
    d_u, d_uu = PAPER.linear_damping[0], PAPER.quadratic_damping[0]
    tc = PAPER.thruster_time_constant

    def rhs(_, s):
        u, t_total = s
        return [(t_total - d_u * u - d_uu * abs(u) * u) / m1, (2 * thrust - t_total) / tc]

    sol = solve_ivp(rhs, (0, 15.0), [0.0, 0.0], t_eval=traj.t, rtol=1e-11, atol=1e-12)
    steady = PAPER.steady_surge_speed(2 * thrust)
    assert np.max(np.abs(traj.u - sol.y[0])) < 0.01 * steady
    assert traj.u[-1] == pytest.approx(steady, rel=1e-3)
    assert np.max(np.abs(traj.v)) < 1e-9 and np.max(np.abs(traj.r)) < 1e-9


def test_sway_decay_time_constant_shows_added_mass():
    params = PAPER.replace({"quadratic_damping.sway": 0.0})
    traj = simulate(params, (0.0, 0.0), duration=3.0, initial_velocity=(0.0, 0.4, 0.0),
                    control_timestep=0.01)
    expected = (params.mass + params.added_mass[1]) / params.linear_damping[1]
    window = (traj.t > 0.05) & (traj.t < 2.0)
    slope = np.polyfit(traj.t[window], np.log(traj.v[window]), 1)[0]
    assert -1.0 / slope == pytest.approx(expected, rel=0.02)
    # Without the added mass the decay would be 2.5 times faster: the test can tell.
    assert abs(-1.0 / slope - params.mass / params.linear_damping[1]) > 0.1 * expected


@pytest.mark.parametrize("preset", ["paper", "otter"])
def test_turning_circle_matches_reference_ode(preset):
    params = VesselParams.preset(preset)
    thrust = (0.2 * params.max_thrust_forward, 0.8 * params.max_thrust_forward)
    duration = 40.0
    traj = simulate(params, thrust, duration=duration)
    ref = reference_ode(params, thrust, duration, traj.t)
    steady = traj.t > 25.0
    ref_r = ref[5][steady].mean()
    assert traj.r[steady].mean() == pytest.approx(ref_r, rel=0.03)
    speed_ref = np.hypot(ref[3], ref[4])[steady].mean()
    radius_ref = speed_ref / ref_r
    radius = traj.speed[steady].mean() / traj.r[steady].mean()
    assert radius == pytest.approx(radius_ref, rel=0.03)
    # The whole track, not just the steady state, follows the reference.
    track_error = np.hypot(traj.x - ref[0], traj.y - ref[1]).max()
    assert track_error < 0.03 * traj.path_length


def test_kinetic_energy_conserved_without_damping():
    params = PAPER.replace(linear_damping=(0, 0, 0), quadratic_damping=(0, 0, 0))
    traj = simulate(params, (0.0, 0.0), duration=20.0, initial_velocity=(1.0, 0.3, 0.6))
    m1, m2, m3 = params.inertia_matrix_diagonal
    energy = 0.5 * (m1 * traj.u**2 + m2 * traj.v**2 + m3 * traj.r**2)
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 0.005
    # The motion is not trivial: the Munk moment exchanges energy between the axes.
    assert np.ptp(traj.r) > 0.1


def test_kinetic_energy_decreases_monotonically_with_damping():
    traj = simulate(PAPER, (0.0, 0.0), duration=20.0, initial_velocity=(1.0, 0.3, 0.6),
                    control_timestep=0.01)
    m1, m2, m3 = PAPER.inertia_matrix_diagonal
    energy = 0.5 * (m1 * traj.u**2 + m2 * traj.v**2 + m3 * traj.r**2)
    assert np.all(np.diff(energy) <= 0.0)
    assert energy[-1] < 1e-3 * energy[0]


def test_drifts_with_the_current():
    current = (0.3, -0.2)
    traj = simulate(PAPER, (0.0, 0.0), duration=30.0, current=current)
    c, s = np.cos(traj.psi[-1]), np.sin(traj.psi[-1])
    ground = np.array([c * traj.u[-1] - s * traj.v[-1], s * traj.u[-1] + c * traj.v[-1]])
    assert np.linalg.norm(ground - current) < 0.01 * np.linalg.norm(current)
    # Starting from rest, the hull has to be accelerated by the water: it lags at first.
    assert np.hypot(traj.u[5], traj.v[5]) < 0.9 * np.linalg.norm(current)


def test_current_matches_reference_ode_while_turning():
    thrust = (0.3 * PAPER.max_thrust_forward, 0.7 * PAPER.max_thrust_forward)
    traj = simulate(PAPER, thrust, duration=20.0, current=(0.2, 0.1))
    ref = reference_ode(PAPER, thrust, 20.0, traj.t, current=(0.2, 0.1))
    assert np.hypot(traj.x - ref[0], traj.y - ref[1]).max() < 0.02 * traj.path_length


def test_halving_physics_timestep_barely_changes_a_turn():
    thrust = (0.3 * PAPER.max_thrust_forward, 0.9 * PAPER.max_thrust_forward)
    coarse = simulate(PAPER, thrust, duration=30.0, physics_timestep=0.01)
    fine = simulate(PAPER, thrust, duration=30.0, physics_timestep=0.005)
    gap = np.hypot(coarse.x - fine.x, coarse.y - fine.y).max()
    assert gap < 0.01 * fine.path_length


def test_thrust_sequence_and_saturation():
    commands = np.zeros((50, 2))
    commands[:, :] = (1e6, -1e6)
    traj = simulate(PAPER, commands, duration=5.0)
    assert traj.thrust[-1] == pytest.approx((PAPER.max_thrust_forward, -PAPER.max_thrust_reverse))
    assert traj.t.shape == (51,) and traj.t[0] == 0.0 and traj.x[0] == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": -1.0}, "duration"),
        ({"duration": float("nan")}, "duration"),
        ({"thrust": np.zeros((3, 2))}, "shape"),
        ({"thrust": (np.nan, 0.0)}, "finite"),
        ({"initial_velocity": (0, 0)}, "initial_velocity"),
        ({"current": (0.1,)}, "current"),
        ({"control_timestep": 0.0}, "control_timestep"),
        ({"physics_timestep": 0.03}, "physics_timestep"),
        ({"duration": 1.05}, "multiple"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, match):
    args = {"params": PAPER, "thrust": (1.0, 1.0), "duration": 1.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        simulate(**args)
