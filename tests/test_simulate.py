"""`simulate` against theory: the 3-DOF model solved independently with scipy."""

import importlib
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from dm_control.rl.control import PhysicsError
from scipy.integrate import solve_ivp

from usv_mujoco import VesselParams, simulate

simulate_module = importlib.import_module("usv_mujoco.vessel.simulate")  # the name is the function

PAPER = VesselParams.preset("paper")
OTTER = VesselParams.preset("otter")
UNDAMPED = {"linear_damping": (0, 0, 0), "quadratic_damping": (0, 0, 0),
            "crossflow_drag_coefficient": 0.0}


def thrust_of(params, q):
    """Thrust of one thruster at lagged state q: the propeller law k n|n|, or q itself."""
    if params.propeller_coefficients is None:
        return q
    k_forward, k_reverse = params.propeller_coefficients
    return (k_forward if q > 0 else k_reverse) * q * abs(q)


def state_command(params, thrust):
    """The lagged state whose steady thrust is ``thrust``, saturated."""
    thrust = min(max(thrust, -params.max_thrust_reverse), params.max_thrust_forward)
    if params.propeller_coefficients is None:
        return thrust
    k_forward, k_reverse = params.propeller_coefficients
    k = k_forward if thrust >= 0 else k_reverse
    return math.copysign(math.sqrt(abs(thrust) / k), thrust)


def reference_ode(params, thrust, duration, t_eval, initial_velocity=(0, 0, 0), current=(0, 0),
                  initial_thrust=(0, 0)):
    """The 3-DOF equations of `usv_mujoco.vessel.params`, written out from its docstring."""
    m, x_g = params.mass, params.cg_x
    a_u, a_v, a_r = params.added_mass
    a_vr = params.added_mass_sway_yaw
    d_lin, d_quad = np.array(params.linear_damping), np.array(params.quadratic_damping)
    m_rb = np.array([[m, 0, 0], [0, m, m * x_g], [0, m * x_g, params.yaw_inertia + m * x_g**2]])
    m_a = np.array([[a_u, 0, 0], [0, a_v, a_vr], [0, a_vr, a_r]])
    strips = np.array(params.crossflow_points)
    commands = [state_command(params, t) for t in thrust]
    vc_world = np.asarray(current, dtype=float)

    def coriolis(p):
        return np.array([[0, 0, -p[1]], [0, 0, p[0]], [p[1], -p[0], 0]])

    def rhs(_, s):
        x, y, psi, u, v, r, q_port, q_stbd = s
        c, sn = math.cos(psi), math.sin(psi)
        uc, vc = c * vc_world[0] + sn * vc_world[1], -sn * vc_world[0] + c * vc_world[1]
        nu, nu_r = np.array([u, v, r]), np.array([u - uc, v - vc, r])
        w = nu_r[1] + strips * r
        drag = params.crossflow_gain * w * np.abs(w)
        crossflow = np.array([0.0, -drag.sum(), -(strips * drag).sum()])
        t_port, t_stbd = thrust_of(params, q_port), thrust_of(params, q_stbd)
        tau = np.array([t_port + t_stbd, 0.0, params.thruster_lever_arm * (t_stbd - t_port)])
        nu_c_dot = np.array([r * vc, -r * uc, 0.0])
        # M_RB nu_dot + M_A (nu_dot - nu_c_dot) + C_RB nu + C_A nu_r + D nu_r = tau
        force = (tau - coriolis(m_rb @ nu) @ nu - coriolis(m_a @ nu_r) @ nu_r
                 - (d_lin + d_quad * np.abs(nu_r)) * nu_r + crossflow + m_a @ nu_c_dot)
        nu_dot = np.linalg.solve(m_rb + m_a, force)
        lag = params.thruster_time_constant
        return [c * u - sn * v, sn * u + c * v, r, *nu_dot,
                (commands[0] - q_port) / lag, (commands[1] - q_stbd) / lag]

    q0 = [state_command(params, t) for t in initial_thrust]
    sol = solve_ivp(rhs, (0, duration), [0, 0, 0, *initial_velocity, *q0], t_eval=t_eval,
                    rtol=1e-10, atol=1e-10, method="DOP853")
    return sol.y


def energy(params, traj):
    (m11, _, _), (_, m22, m23), (_, _, m33) = params.mass_matrix
    return 0.5 * (m11 * traj.u**2 + m22 * traj.v**2 + 2 * m23 * traj.v * traj.r
                  + m33 * traj.r**2)


def test_surge_step_matches_ode():
    thrust = 0.6 * PAPER.max_thrust_forward
    traj = simulate(PAPER, (thrust, thrust), duration=15.0)
    ref = reference_ode(PAPER, (thrust, thrust), 15.0, traj.t)
    steady = PAPER.steady_surge_speed(2 * thrust)
    assert np.max(np.abs(traj.u - ref[3])) < 1e-3 * steady
    assert traj.u[-1] == pytest.approx(steady, rel=1e-6)
    assert np.max(np.abs(traj.v)) < 1e-9 and np.max(np.abs(traj.r)) < 1e-9


def test_propeller_lag_gives_the_squared_rise_of_thrust():
    traj = simulate(OTTER, (OTTER.max_thrust_forward,) * 2, duration=0.5, control_timestep=0.01)
    expected = OTTER.max_thrust_forward * (1 - np.exp(-traj.t / OTTER.thruster_time_constant)) ** 2
    np.testing.assert_allclose(traj.thrust[:, 0], expected, rtol=1e-9, atol=1e-9)


def test_sway_decay_time_constant_shows_added_mass():
    params = PAPER.replace(crossflow_drag_coefficient=0.0, cg_x=0.0)
    traj = simulate(params, (0.0, 0.0), duration=3.0, initial_velocity=(0.0, 0.4, 0.0),
                    control_timestep=0.01)
    expected = (params.mass + params.added_mass[1]) / params.linear_damping[1]
    window = (traj.t > 0.05) & (traj.t < 2.0)
    slope = np.polyfit(traj.t[window], np.log(traj.v[window]), 1)[0]
    assert -1.0 / slope == pytest.approx(expected, rel=0.02)
    # Without the added mass the decay would be 2 times faster: the test can tell.
    assert abs(-1.0 / slope - params.mass / params.linear_damping[1]) > 0.1 * expected


@pytest.mark.parametrize(
    ("preset", "changes"),
    [("paper", {}), ("otter", {}), ("otter", {"added_mass_sway_yaw": -8.0}),
     ("otter", {"propeller_coefficients": None, "cg_x": -0.2})],
    ids=["paper", "otter", "otter-sway-yaw-added-mass", "otter-thrust-lag-cg-aft"],
)
def test_turning_circle_matches_reference_ode(preset, changes):
    params = VesselParams.preset(preset).replace(changes)
    thrust = (0.2 * params.max_thrust_forward, 0.8 * params.max_thrust_forward)
    duration = 40.0
    traj = simulate(params, thrust, duration=duration)
    ref = reference_ode(params, thrust, duration, traj.t)
    steady = traj.t > 25.0
    assert traj.r[steady].mean() == pytest.approx(ref[5][steady].mean(), rel=1e-3)
    speed_ref = np.hypot(ref[3], ref[4])[steady].mean()
    assert traj.speed[steady].mean() == pytest.approx(speed_ref, rel=1e-3)
    # The whole track, not just the steady state, follows the reference.
    track_error = np.hypot(traj.x - ref[0], traj.y - ref[1]).max()
    assert track_error < 2e-3 * traj.path_length


@pytest.mark.parametrize("preset", ["paper", "otter"])
def test_kinetic_energy_conserved_without_damping(preset):
    params = VesselParams.preset(preset).replace(UNDAMPED)
    traj = simulate(params, (0.0, 0.0), duration=60.0, initial_velocity=(1.0, 0.3, 0.6))
    e = energy(params, traj)
    assert np.max(np.abs(e / e[0] - 1.0)) < 1e-9
    # The motion is not trivial: the Munk moment exchanges energy between the axes.
    assert np.ptp(traj.r) > 0.1


def test_kinetic_energy_decreases_monotonically_with_damping():
    traj = simulate(PAPER, (0.0, 0.0), duration=20.0, initial_velocity=(1.0, 0.3, 0.6),
                    control_timestep=0.01)
    e = energy(PAPER, traj)
    assert np.all(np.diff(e) <= 0.0)
    assert e[-1] < 1e-3 * e[0]


def test_drifts_with_the_current():
    current = (0.3, -0.2)
    traj = simulate(PAPER, (0.0, 0.0), duration=30.0, current=current)
    c, s = np.cos(traj.psi[-1]), np.sin(traj.psi[-1])
    ground = np.array([c * traj.u[-1] - s * traj.v[-1], s * traj.u[-1] + c * traj.v[-1]])
    assert np.linalg.norm(ground - current) < 0.01 * np.linalg.norm(current)
    # Starting from rest, the hull has to be accelerated by the water: it lags at first.
    assert np.hypot(traj.u[5], traj.v[5]) < 0.9 * np.linalg.norm(current)


@pytest.mark.parametrize("preset", ["paper", "otter"])
def test_current_matches_reference_ode_while_turning(preset):
    params = VesselParams.preset(preset)
    thrust = (0.3 * params.max_thrust_forward, 0.7 * params.max_thrust_forward)
    traj = simulate(params, thrust, duration=20.0, current=(0.2, 0.1))
    ref = reference_ode(params, thrust, 20.0, traj.t, current=(0.2, 0.1))
    assert np.hypot(traj.x - ref[0], traj.y - ref[1]).max() < 2e-3 * traj.path_length


def test_starts_from_a_given_thrust_state():
    full = OTTER.max_thrust_forward
    traj = simulate(OTTER, (full, full), duration=2.0, initial_velocity=(OTTER.top_speed, 0, 0),
                    initial_thrust=(full, full))
    np.testing.assert_allclose(traj.u, OTTER.top_speed, rtol=1e-9)
    np.testing.assert_allclose(traj.thrust, full, rtol=1e-9)


def test_cg_is_forward_of_the_body_origin():
    traj = simulate(OTTER, (0.0, OTTER.max_thrust_forward), duration=10.0)
    np.testing.assert_allclose(np.hypot(traj.x_cg - traj.x, traj.y_cg - traj.y), OTTER.cg_x)
    np.testing.assert_allclose(traj.v_cg, traj.v + OTTER.cg_x * traj.r)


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
        ({"initial_thrust": (0, np.inf)}, "initial_thrust"),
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


@pytest.mark.parametrize(("params", "kwargs"), [
    (PAPER.replace({"yaw_inertia": 1e308}), {}),
    (PAPER.replace({"added_mass.sway": 1e300}), {"thrust": (3.0, 12.0)}),
    (PAPER, {"current": (1e300, 0.0)}),
])
def test_a_blow_up_raises_instead_of_returning_the_reset_state(params, kwargs, tmp_path,
                                                              monkeypatch):
    monkeypatch.chdir(tmp_path)  # where MuJoCo logs its warning (MUJOCO_LOG.TXT)
    args = {"thrust": (1.0, 1.0), "duration": 5.0, **kwargs}
    with pytest.raises(PhysicsError, match=r"the dynamics blew up by t = 0.1 s \(mjWARN_BADQACC"):
        simulate(params, **args)


def test_the_step_limit_is_exact_and_named(monkeypatch):
    monkeypatch.setattr(simulate_module, "MAX_STEPS", 5)
    assert len(simulate(PAPER, (1.0, 1.0), duration=0.5).t) == 6
    with pytest.raises(ValueError, match=r"0.6 s / 0.1 s is 6 control steps; simulate samples at "
                                         r"most MAX_STEPS = 5"):
        simulate(PAPER, (1.0, 1.0), duration=0.6)


def test_sizes_that_cannot_fit_are_refused_up_front_under_a_memory_limit():
    code = textwrap.dedent("""
        import resource
        from usv_mujoco import VesselParams, simulate
        with open("/proc/self/status") as f:
            size = next(int(l.split()[1]) for l in f if l.startswith("VmSize:")) * 1024
        resource.setrlimit(resource.RLIMIT_AS, (size + 2**29, size + 2**29))  # 512 MiB more
        for kwargs in ({"duration": 1e9}, {"duration": 1, "control_timestep": 1e-9}):
            try:
                simulate(VesselParams.preset("paper"), thrust=(1, 1), **kwargs)
            except ValueError as err:
                print(err)
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == 2 and all("simulate samples at most MAX_STEPS = 10000000" in line
                                   for line in lines), lines


def test_a_control_step_shorter_than_the_physics_step_is_refused():
    with pytest.raises(ValueError, match=r"control_timestep \(0.001 s\) must be a whole multiple "
                                         r"of physics_timestep \(0.01 s\)"):
        simulate(PAPER, (1.0, 1.0), duration=0.001, control_timestep=0.001)
