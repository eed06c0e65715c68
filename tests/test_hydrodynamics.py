"""The energy-consistent velocity update, on its own."""

import math

import numpy as np
import pytest

from usv_mujoco import VesselParams
from usv_mujoco.vessel.hydrodynamics import HydroCoefficients, kinetic_energy, step_body_velocity

PAPER = VesselParams.preset("paper")


def test_undamped_step_conserves_energy_exactly_for_any_dt():
    params = PAPER.replace(linear_damping=(0, 0, 0), quadratic_damping=(0, 0, 0))
    coeffs = HydroCoefficients.from_params(params)
    for dt in (0.001, 0.05, 0.5):
        u, v, r = 1.0, -0.4, 0.7
        e0 = kinetic_energy(coeffs, u, v, r)
        for _ in range(200):
            u, v, r = step_body_velocity(coeffs, u, v, r, 0.0, (0, 0, 0), (0, 0), dt)
        assert kinetic_energy(coeffs, u, v, r) == pytest.approx(e0, rel=1e-12)


def test_damped_step_dissipates():
    coeffs = HydroCoefficients.from_params(PAPER)
    u, v, r = 1.0, 0.5, -0.5
    energy = kinetic_energy(coeffs, u, v, r)
    for _ in range(100):
        u, v, r = step_body_velocity(coeffs, u, v, r, 0.0, (0, 0, 0), (0, 0), 0.05)
        new = kinetic_energy(coeffs, u, v, r)
        assert new < energy
        energy = new


def test_second_order_convergence():
    """Velocity dynamics alone (no current, so heading does not enter) converge as dt^2."""
    coeffs = HydroCoefficients.from_params(PAPER)
    tau = (5.0, 0.0, 0.8)

    def run(dt):
        u, v, r = 0.5, 0.1, 0.0
        for _ in range(round(1.0 / dt)):
            u, v, r = step_body_velocity(coeffs, u, v, r, 0.0, tau, (0.0, 0.0), dt)
        return np.array([u, v, r])

    exact = run(1e-4)
    e1 = np.abs(run(0.02) - exact).max()
    e2 = np.abs(run(0.01) - exact).max()
    assert math.log2(e1 / e2) > 1.7


def test_steady_surge_balances_drag():
    coeffs = HydroCoefficients.from_params(PAPER)
    u_steady = PAPER.steady_surge_speed(10.0)
    u, v, r = step_body_velocity(coeffs, u_steady, 0.0, 0.0, 0.0, (10.0, 0, 0), (0, 0), 0.01)
    assert (u, v, r) == pytest.approx((u_steady, 0.0, 0.0), abs=1e-12)


def test_rest_in_current_is_accelerated_along_it():
    coeffs = HydroCoefficients.from_params(PAPER)
    u, v, r = step_body_velocity(coeffs, 0.0, 0.0, 0.0, 0.0, (0, 0, 0), (0.3, 0.0), 0.01)
    assert u > 0 and abs(v) < 1e-12 and abs(r) < 1e-12
