"""The energy-consistent velocity update and the cross-flow drag, on their own."""

import math

import numpy as np
import pytest

from usv_mujoco import VesselParams
from usv_mujoco.vessel.hydrodynamics import (
    HydroCoefficients,
    crossflow_damping,
    kinetic_energy,
    step_body_velocity,
)

PAPER = VesselParams.preset("paper")
OTTER = VesselParams.preset("otter")
UNDAMPED = {"linear_damping": (0, 0, 0), "quadratic_damping": (0, 0, 0),
            "crossflow_drag_coefficient": 0.0}


def direct_crossflow(params, v_r, r):
    """(Y, N) of the strip sum written out as Fossen's gnc.crossFlowDrag does it."""
    x = np.array(params.crossflow_points)
    w = v_r + x * r
    q = params.crossflow_gain * w * np.abs(w)
    return -q.sum(), -(x * q).sum()


def test_crossflow_closed_form_equals_the_strip_sum():
    rng = np.random.default_rng(0)
    hull = HydroCoefficients.from_params(OTTER).hull
    cases = [(0.0, 0.0), (0.3, 0.0), (-0.3, 0.0), (0.0, 0.4), (0.0, -0.4), (1.0, 1.0),
             (-1.0, -0.01), (0.2, -0.0), *rng.normal(scale=(0.8, 0.5), size=(500, 2))]
    for v, r in cases:
        d22, d23, d33 = crossflow_damping(hull, v, r)
        y, n = direct_crossflow(OTTER, v, r)
        assert d22 * v + d23 * r == pytest.approx(-y, rel=1e-12, abs=1e-12)
        assert d23 * v + d33 * r == pytest.approx(-n, rel=1e-12, abs=1e-12)
        assert d22 >= 0 and d33 >= 0 and d22 * d33 >= d23 * d23 * (1 - 1e-12)


@pytest.mark.parametrize("preset", ["paper", "otter"])
def test_undamped_step_conserves_energy_exactly_for_any_dt(preset):
    params = VesselParams.preset(preset).replace(UNDAMPED)
    coeffs = HydroCoefficients.from_params(params)
    for dt in (0.001, 0.05, 0.5):
        u, v, r = 1.0, -0.4, 0.7
        e0 = kinetic_energy(coeffs.hull, u, v, r)
        for _ in range(200):
            u, v, r = step_body_velocity(coeffs, (u, v, r), 0.0, (0, 0, 0), None, dt)
        assert kinetic_energy(coeffs.hull, u, v, r) == pytest.approx(e0, rel=1e-12)


def test_damped_step_dissipates_with_the_crossflow_drag():
    coeffs = HydroCoefficients.from_params(OTTER)
    u, v, r = 1.0, 0.5, -0.5
    energy = kinetic_energy(coeffs.hull, u, v, r)
    for dt in (0.01, 0.5):
        for _ in range(100):
            u, v, r = step_body_velocity(coeffs, (u, v, r), 0.0, (0, 0, 0), None, dt)
            new = kinetic_energy(coeffs.hull, u, v, r)
            assert new <= energy
            energy = new


def test_second_order_convergence():
    """Velocity dynamics alone (no current, so heading does not enter) converge as dt^2."""
    coeffs = HydroCoefficients.from_params(OTTER)
    tau = (150.0, 0.0, 40.0)

    def run(dt):
        u, v, r = 1.5, 0.1, 0.0
        for _ in range(round(1.0 / dt)):
            u, v, r = step_body_velocity(coeffs, (u, v, r), 0.0, tau, None, dt)
        return np.array([u, v, r])

    exact = run(1e-4)
    e1 = np.abs(run(0.02) - exact).max()
    e2 = np.abs(run(0.01) - exact).max()
    assert math.log2(e1 / e2) > 1.8


def test_steady_surge_balances_drag():
    coeffs = HydroCoefficients.from_params(PAPER)
    u_steady = PAPER.steady_surge_speed(10.0)
    u, v, r = step_body_velocity(coeffs, (u_steady, 0.0, 0.0), 0.0, (10.0, 0, 0), None, 0.01)
    assert (u, v, r) == pytest.approx((u_steady, 0.0, 0.0), abs=1e-12)


def test_rest_in_current_is_accelerated_along_it():
    coeffs = HydroCoefficients.from_params(PAPER)
    u, v, r = step_body_velocity(coeffs, (0.0, 0.0, 0.0), 0.0, (0, 0, 0), (0.3, 0.0), 0.01)
    assert u > 0 and abs(v) < 1e-12 and abs(r) < 1e-12


def test_zero_current_is_still_water_bit_for_bit():
    coeffs = HydroCoefficients.from_params(OTTER)
    nu, psi = (1.2, -0.3, 0.25), 0.7
    still = step_body_velocity(coeffs, nu, psi, (100.0, 0.0, 20.0), None, 0.01)
    zero = step_body_velocity(coeffs, nu, psi, (100.0, 0.0, 20.0), (0.0, 0.0), 0.01)
    assert still == zero
