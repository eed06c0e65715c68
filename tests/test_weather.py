"""The wind and wave loads in the compiled step (`usv_mujoco.vessel.weather` through
`simulate` and the suite's batches): calm weather is the same bits as none, a free hull in
long waves moves with the water, the mean drift, Blendermann's beam wind on a held hull, the
environments' own realizations, bad settings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from usv_mujoco import suite
from usv_mujoco.vessel.coupling import VesselDynamics
from usv_mujoco.vessel.model import build_model
from usv_mujoco.vessel.params import VesselParams
from usv_mujoco.vessel.simulate import simulate
from usv_mujoco.vessel.special import cos_and_sin
from usv_mujoco.vessel.waves import SeaState, WaveField, wave_loads
from usv_mujoco.vessel.weather import weather_loads
from usv_mujoco.vessel.wind import WindField, blendermann94

PAPER = VesselParams.preset("paper")
CALM_WIND = WindField(0.0, gust_components=0)
CALM_SEA = SeaState(3, (0.0, 8.0), components=8)
"""A calm sea of 8 silent components: the step adds their exactly zero loads."""


def _trajectory_arrays(run):
    return np.column_stack((run.x, run.y, run.psi, run.u, run.v, run.r, run.thrust))


@pytest.mark.parametrize("vessel", ["paper", "undamped"])
def test_calm_weather_is_the_same_bits_as_none(vessel):
    """Zero wind and a calm sea add exactly nothing; the undamped hull's energy bookkeeping
    (conserved to round-off by the midpoint step) is the same bits with them."""
    params = PAPER if vessel == "paper" else PAPER.replace(
        linear_damping=(0.0, 0.0, 0.0), quadratic_damping=(0.0, 0.0, 0.0),
        crossflow_drag_coefficient=0.0)
    thrust = np.tile([[6.0, 2.0]], (100, 1)) if vessel == "paper" else (0.0, 0.0)
    start = (0.8, 0.3, 0.4) if vessel == "undamped" else (0.0, 0.0, 0.0)
    calm = simulate(params, thrust, 10.0, initial_velocity=start)
    weathered = simulate(params, thrust, 10.0, initial_velocity=start, wind=CALM_WIND,
                         waves=CALM_SEA)
    np.testing.assert_array_equal(_trajectory_arrays(weathered), _trajectory_arrays(calm))


@pytest.mark.slow
@pytest.mark.parametrize("travel", [0.0, math.pi / 2, 2.5])
def test_a_free_hull_in_long_waves_follows_the_orbital_velocity(travel):
    """Without thrust, in a regular wave 40 hull lengths long, the simulated hull's velocity
    over ground follows the water's orbital velocity at its place (amplitude and phase) within
    3 % of the orbital speed. Why 3 %: the long-wave model's loads are exact in the limit kL
    -> 0; at k L = 2 pi / 40 the hull averages the wave over its length (sinc(kL/2) = 1 - 0.4 %
    in surge), the CG 0.08 m off the origin couples sway and yaw, and the rigid body's own
    mass is MuJoCo's compiled one; each is below 1 %, together below 3 %."""
    omega = math.sqrt(9.81 * 2.0 * math.pi / (40.0 * PAPER.hull_length))
    field = WaveField.regular(0.05, omega, direction=travel, phase=0.4)
    run = simulate(PAPER, (0.0, 0.0), 40.0, waves=field)
    late = run.t >= 20.0  # after the start-up transient (the hull starts at rest, the water not)
    east = run.u * np.cos(run.psi) - run.v * np.sin(run.psi)
    north = run.u * np.sin(run.psi) + run.v * np.cos(run.psi)
    water = field.velocity(run.x, run.y, run.t, PAPER.draft)
    error = np.hypot(east - water[0], north - water[1])[late]
    speed = np.hypot(*water)[late]
    assert speed.max() == pytest.approx(omega * 0.05, rel=0.01)
    assert error.max() < 0.03 * speed.max()


@pytest.mark.parametrize("heading", [0.0, 1.0, 2.2, 4.0])
def test_mean_wave_load_on_a_held_hull_is_the_drift_along_the_travel_scaling_with_a_squared(
        heading):
    """Over one period of a regular wave the first-order load on a held hull averages to
    zero, and what is left points along the waves' travel, four times as large for twice the
    amplitude."""
    omega, travel = 6.0, 0.7
    t = np.linspace(0.0, 2.0 * math.pi / omega, 400, endpoint=False)
    means = []
    for amplitude in (0.01, 0.02):
        loads = wave_loads(WaveField.regular(amplitude, omega, travel), PAPER,
                           (0.2, -0.1, heading), (0.0, 0.0, 0.0), t)
        total = (loads.first_order + loads.drift).mean(axis=1)
        np.testing.assert_allclose(loads.first_order.mean(axis=1), 0.0,
                                   atol=1e-9 * np.abs(loads.first_order).max())
        means.append(total)
    np.testing.assert_allclose(means[1], 4.0 * means[0], rtol=1e-6,
                               atol=1e-9 * np.abs(means[0]).max())
    c, s = math.cos(heading), math.sin(heading)
    east, north = c * means[0][0] - s * means[0][1], s * means[0][0] + c * means[0][1]
    along = east * math.cos(travel) + north * math.sin(travel)
    assert along > 0 and abs(means[0][2]) < 1e-9 * along


def test_a_free_hull_in_short_waves_drifts_along_their_travel():
    """Short waves (k T ~ 0.5), which the hull reflects, push a free hull along their travel,
    the further the higher they are."""
    travel, drifts = 1.2, []
    for amplitude in (0.02, 0.04):
        field = WaveField.regular(amplitude, 6.0, travel)
        run = simulate(PAPER, (0.0, 0.0), 30.0, waves=field)
        drifts.append(run.x[-1] * math.cos(travel) + run.y[-1] * math.sin(travel))
    assert 0 < drifts[0] and drifts[1] > 2.0 * drifts[0]


@pytest.mark.parametrize("psi", [0.0, 1.1])
def test_a_steady_beam_wind_on_a_held_hull_gives_blendermanns_sway_force_and_yaw_moment(psi):
    """The load the step adds for a hull at rest in a steady wind from port is MSS's
    ``blendermann94`` at 90 deg (Fossen's y to starboard and N clockwise, so negative here)."""
    model = build_model(PAPER)
    import mujoco

    dynamics = VesselDynamics(model, mujoco.MjData(model), PAPER)
    speed = 8.0
    to_starboard = (math.sin(psi) * speed, -math.cos(psi) * speed)
    dynamics.weather.set(0, to_starboard)
    w = PAPER.windage
    expected = blendermann94(math.pi / 2, speed, w.frontal_area, w.lateral_area,
                             w.centroid_height, w.centroid_forward, w.length_overall,
                             w.coefficients).tau_w
    X, Y, N = weather_loads(dynamics.weather.record(), 0, 0.01, (0.3, -2.0),
                            (math.cos(psi), math.sin(psi)), (0.0, 0.0, 0.0), (0.0, 0.0))
    assert (Y, N) == pytest.approx((-expected[1], -expected[2]), rel=1e-12)
    assert abs(X) < 1e-12 * abs(Y)
    q = 0.5 * 1.224 * speed**2
    assert -Y == pytest.approx(q * w.lateral_area * w.coefficients.CDt, rel=1e-12)


def test_a_steady_beam_wind_pushes_a_free_hull_downwind():
    wind = WindField(6.0, direction=math.pi / 2, gust_components=0)
    run = simulate(PAPER, (0.0, 0.0), 20.0, wind=wind)
    assert run.y[-1] > 0.5 and abs(run.x[-1]) < 0.5 * run.y[-1]


def test_each_environment_of_a_batch_draws_its_own_weather_from_its_seed():
    """Environment i of a batch is the single environment seeded as it (scene and weather),
    and the weather differs between seeds."""
    kwargs = {"wind": WindField(5.0, 0.3, gust_components=8),
              "waves": SeaState(7, (0.15, 3.5, 3.3), direction=1.0, components=12)}
    batch = suite.load_batch("usv", "path_planning", 2, seeds=[3, 4], task_kwargs=kwargs,
                             threads=1)
    batch.reset()
    singles = [suite.load("usv", "path_planning", task_kwargs={"random": s, **kwargs})
               for s in (3, 4)]
    for env in singles:
        env.reset()
    (physics,) = batch.physics
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(physics.weather.waves[i], env.physics.weather.waves[0])
        np.testing.assert_array_equal(physics.weather.gusts[i], env.physics.weather.gusts[0])
    assert not np.array_equal(physics.weather.waves[0], physics.weather.waves[1])
    for _ in range(5):
        batch.step(np.array([2, 2]))
        for env in singles:
            env.step(2)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(batch.core.state["own_history"][i],
                                      env.task.core.state["own_history"][0])


@njit
def _cos_and_sin_many(theta):
    cos, sin = np.empty_like(theta), np.empty_like(theta)
    for j in range(theta.size):
        cos[j], sin[j] = cos_and_sin(theta[j])
    return cos, sin


def test_the_kernels_cosine_and_sine_are_the_librarys_to_round_off_at_any_phase():
    """The wave phases' reduced cosine and sine (Cody-Waite and a series) agree with the
    library's within 5e-16 at phases up to 10^6 rad (hours of a wave's clock, far out), and
    beyond the exact reduction's range stay within the rounding the phase itself carries
    (half an ulp of theta, 1.1e-16 |theta|)."""
    theta = np.random.default_rng(0).uniform(-1.0, 1.0, 160_000) * np.repeat(
        [2.0, 30.0, 1e3, 1e6], 40_000)
    cos, sin = _cos_and_sin_many(theta)
    assert np.abs(cos - np.cos(theta)).max() < 5e-16
    assert np.abs(sin - np.sin(theta)).max() < 5e-16
    far = np.random.default_rng(1).uniform(-1.0, 1.0, 20_000) * np.repeat([1e9, 1e12], 10_000)
    cos, sin = _cos_and_sin_many(far)
    error = np.maximum(np.abs(cos - np.cos(far)), np.abs(sin - np.sin(far)))
    assert np.all(error < 2.0**-53 * np.abs(far))


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda: simulate(PAPER, (0, 0), 1.0, wind=5.0), "wind must be None, a WindField"),
    (lambda: simulate(PAPER, (0, 0), 1.0, waves="calm"), "waves must be None, a SeaState"),
    (lambda: simulate(PAPER, (0, 0), 1.0, wind=CALM_WIND, seed=1.5), "seed must be an "
                                                                     "integer, got 1.5"),
    (lambda: simulate(PAPER.replace(windage=None), (0, 0), 1.0, wind=WindField(3.0)),
     "VesselParams.windage is None"),
    (lambda: suite.load("usv", "path_planning", task_kwargs={"wind": {"speed": 3}}),
     "unknown WindField fields ['speed']"),
    (lambda: suite.load("usv", "path_planning", task_kwargs={"waves": 3}),
     "waves must be None, a SeaState or a mapping"),
    (lambda: suite.load("usv", "path_planning", task_kwargs={
        "vessel": PAPER.replace(pontoons=None), "waves": CALM_SEA}),
     "VesselParams.pontoons is None"),
    (lambda: VesselParams.preset("paper").replace(windage=(1.0, 2.0)), "windage must be None "
                                                                        "or a Windage"),
])
def test_bad_weather_settings_are_one_clear_error(call, fragment):
    with pytest.raises(ValueError) as err:
        call()
    assert fragment in str(err.value)


def test_a_straight_run_in_a_beam_wind_drifts_and_loses_speed_the_more_the_stronger_it_is():
    """Course north at full speed, wind blowing east (from port): the autopilot crabs the bow
    into it (negative drift angle) and the wind's drag costs speed over ground."""
    from usv_mujoco.vessel.maneuvering import straight_run

    calm = straight_run(PAPER)
    assert calm.speed_loss == 0.0 and abs(calm.drift_angle_deg) < 0.05
    assert calm.speed_m_s == pytest.approx(PAPER.top_speed, rel=0.01)
    runs = [straight_run(PAPER, WindField(speed, 0.0, gust_components=16)) for speed in (3, 7)]
    assert 0 > runs[0].drift_angle_deg > runs[1].drift_angle_deg
    assert 0 < runs[0].speed_loss < runs[1].speed_loss < 0.5
