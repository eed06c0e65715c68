"""Cost of the hydrodynamic step: `simulate` against a bare `mujoco.mj_step` loop.

Prints simulated seconds per wall second for both on the same compiled model, and their ratio
(target: the full step costs at most 1.5x the bare one), and the bare loop again with MuJoCo's
stage timers on (the Python bindings' default clock, which the package turns off:
`usv_mujoco.vessel.native.mujoco_timers`). Run: ``python benchmarks/physics.py``.
"""

from __future__ import annotations

import argparse
import time

import mujoco

from usv_mujoco import VesselParams, simulate
from usv_mujoco.vessel.coupling import VesselDynamics
from usv_mujoco.vessel.model import build_model
from usv_mujoco.vessel.native import mujoco_timers


def bare_rate(params: VesselParams, sim_seconds: float) -> float:
    """Simulated s per wall s of mj_step alone (thrusters on, no hydrodynamics)."""
    model = build_model(params)
    data = mujoco.MjData(model)
    VesselDynamics(model, data, params).command_thrust(0.5 * params.max_thrust_forward,
                                                       0.7 * params.max_thrust_forward)
    n = round(sim_seconds / model.opt.timestep)
    start = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    return sim_seconds / (time.perf_counter() - start)


def simulate_rate(params: VesselParams, sim_seconds: float) -> float:
    """Simulated s per wall s of `simulate` (model build included)."""
    thrust = (0.5 * params.max_thrust_forward, 0.7 * params.max_thrust_forward)
    start = time.perf_counter()
    simulate(params, thrust, sim_seconds)
    return sim_seconds / (time.perf_counter() - start)


def profile(params: VesselParams, n: int = 20000) -> dict[str, float]:
    """Microseconds per substep spent in each part of the hydrodynamic step."""
    model = build_model(params)
    data = mujoco.MjData(model)
    dynamics = VesselDynamics(model, data, params)
    dynamics.step(1)  # compiled (or loaded) before timing
    parts = {}
    start = time.perf_counter()
    dynamics.step(n)
    parts["VesselDynamics.step (force + mj_step, compiled)"] = (
        (time.perf_counter() - start) / n * 1e6
    )
    start = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    parts["mujoco.mj_step from Python"] = (time.perf_counter() - start) / n * 1e6
    return parts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=300.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each, best kept")
    args = parser.parse_args()
    params = VesselParams.preset("paper")
    bare = max(bare_rate(params, args.seconds) for _ in range(args.repeats))
    full = max(simulate_rate(params, args.seconds) for _ in range(args.repeats))
    print(f"bare mujoco.mj_step loop : {bare:10.0f} simulated s / wall s")
    print(f"simulate (hydrodynamics) : {full:10.0f} simulated s / wall s")
    print(f"cost ratio full / bare   : {bare / full:10.2f}x   (target <= 1.5x)")
    mujoco_timers(True)
    try:
        timed = max(bare_rate(params, args.seconds) for _ in range(args.repeats))
    finally:
        mujoco_timers(False)
    print(f"bare loop, timers on     : {timed:10.0f} simulated s / wall s ({bare / timed:.2f}x "
          f"as slow as with them off)")
    print("profile, microseconds per 0.01 s substep:")
    for name, us in profile(params).items():
        print(f"  {name:52s} {us:6.2f}")


if __name__ == "__main__":
    main()
