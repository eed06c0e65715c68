"""The paper's boat in the wind and waves of the suite's variants: tracks, drift and speed loss.

    python examples/wind_and_waves.py [--out DIR]

Left: 40 s with both thrusters held at the thrust of the scenes' 1 m/s cruise, heading north
from the origin, in calm water and in the weather of ``path_planning_wind`` (5 m/s gusty wind
blowing east), ``path_planning_waves`` (WMO sea state 2, travelling east) and
``path_planning_storm`` (7 m/s and sea state 3), each drawn from seed 0 (`simulate`). Right:
`usv_mujoco.vessel.maneuvering.straight_run` at full speed through the autopilot, course
north, in a beam wind of 0 to 10 m/s: the drift angle it crabs at and the speed lost over
ground. Prints both figures' numbers and writes ``DIR/wind_and_waves.png`` (default
``examples/``). Takes about a minute.
"""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path

from usv_mujoco import VesselParams, simulate
from usv_mujoco.io import atomic_write_bytes
from usv_mujoco.suite import constants
from usv_mujoco.suite.task_table import TASKS
from usv_mujoco.vessel.maneuvering import straight_run
from usv_mujoco.vessel.waves import SeaState
from usv_mujoco.vessel.wind import WindField

EXAMPLES = Path(__file__).resolve().parent
VARIANTS = ("path_planning", "path_planning_wind", "path_planning_waves", "path_planning_storm")
WIND_SPEEDS = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0)


def weather(task: str) -> dict:
    """The variant's wind and waves as `simulate` takes them, turned by -90 deg: `simulate`
    starts heading east, the scenes north, so the weather that crosses the scenes' route
    crosses its start heading when it blows south; the plot turns the tracks back."""
    defaults, out = TASKS[task].defaults, {}
    for name, kind in (("wind", WindField), ("waves", SeaState)):
        if name in defaults:
            setting = dict(defaults[name])
            setting["direction"] -= math.pi / 2
            out[name] = kind(**setting)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=EXAMPLES, help="where the PNG goes")
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = VesselParams.preset("paper")
    cruise = params.linear_damping[0] * constants.CRUISE_SPEED_M_S + params.quadratic_damping[
        0] * constants.CRUISE_SPEED_M_S**2
    fig, (tracks, drift) = plt.subplots(1, 2, figsize=(11, 4.8))
    for task in VARIANTS:
        run = simulate(params, (0.5 * cruise, 0.5 * cruise), 40.0, control_timestep=0.2,
                       physics_timestep=constants.PHYSICS_TIMESTEP_S,
                       initial_velocity=(constants.CRUISE_SPEED_M_S, 0.0, 0.0), seed=0,
                       **weather(task))
        x, y = -run.y, run.x  # turned by +90 deg: the start heading north, as in the scenes
        tracks.plot(x, y, label=task)
        print(f"{task:22s} after 40 s: {x[-1]:+6.2f} m east, {y[-1]:6.2f} m north, heading "
              f"{math.degrees(run.psi[-1]) + 90:6.1f} deg")
    tracks.set_aspect("equal", adjustable="datalim")
    tracks.set_xlabel("x east (m)")
    tracks.set_ylabel("y north (m)")
    tracks.set_title("equal thrust (1 m/s cruise), weather of each variant", fontsize=9)
    tracks.legend(fontsize=7)
    runs = [straight_run(params, WindField(s, 0.0, gust_components=16)) for s in WIND_SPEEDS]
    for s, r in zip(WIND_SPEEDS, runs, strict=True):
        print(f"beam wind {s:4.1f} m/s: drift angle {r.drift_angle_deg:+6.2f} deg, speed "
              f"{r.speed_m_s:.3f} m/s, speed loss {100 * r.speed_loss:5.1f} %")
    drift.plot(WIND_SPEEDS, [-r.drift_angle_deg for r in runs], "o-", label="drift angle (deg)")
    drift.plot(WIND_SPEEDS, [100 * r.speed_loss for r in runs], "s-", label="speed loss (%)")
    drift.set_xlabel("mean wind speed, blowing east (m/s)")
    drift.set_title("course-keeping straight run north at full speed", fontsize=9)
    drift.legend(fontsize=7)
    drift.grid(alpha=0.3)
    fig.tight_layout()
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=100)
    path = args.out / "wind_and_waves.png"
    atomic_write_bytes(path, png.getvalue())
    print(f"plot: {path}")


if __name__ == "__main__":
    main()
