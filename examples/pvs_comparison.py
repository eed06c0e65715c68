"""Our Otter over Fossen's: PythonVehicleSimulator's five manoeuvres, one figure each.

    python examples/pvs_comparison.py [--out DIR]

Runs the `otter` preset through the five open-loop manoeuvres of the PVS reference
(``tests/data/otter_reference.json``; provenance in ``tests/data/README.md``) with the same
thrust per propeller, prints the summary figures beside PVS's (both variants) and writes one
PNG per manoeuvre (``DIR/pvs_<manoeuvre>.png``, default ``examples/``): the CG's path, its
speed, the yaw rate and the thrust of each propeller, ours over PVS. Takes a few seconds.
"""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import numpy as np

from usv_mujoco import VesselParams, simulate
from usv_mujoco.io import atomic_write_bytes
from usv_mujoco.vessel.measures import summary_figures

EXAMPLES = Path(__file__).resolve().parent
REFERENCE = EXAMPLES.parent / "tests" / "data" / "otter_reference.json"
KINDS = {"A_straight": "straight", "B_turn_25_100": "turn", "C_turn_0_100": "turn",
         "D_stop": "stop", "E_reverse": "straight"}


def run(otter: VesselParams, manoeuvre: dict, sample_s: float):
    """Our trajectory of one manoeuvre of the reference, started as PVS was."""
    [(_, port, starboard)] = manoeuvre["schedule"]
    moving = manoeuvre["start"].startswith("steady full speed")
    full = otter.max_thrust_forward
    return simulate(otter, (port, starboard), manoeuvre["duration_s"], control_timestep=sample_s,
                    initial_velocity=(otter.top_speed, 0.0, 0.0) if moving else (0, 0, 0),
                    initial_thrust=(full, full) if moving else (0.0, 0.0))


def figure_rows(key: str, traj, variants: dict) -> list[str]:
    ours = summary_figures(KINDS[key], traj.t, traj.x_cg, traj.y_cg, traj.psi, traj.u,
                           traj.v_cg, traj.r)
    rows = []
    for name, corrected in variants["corrected"]["figures"].items():
        if name not in ours or name == "initial_speed_m_s":
            continue
        published = variants["published"]["figures"][name]
        error = "" if abs(corrected) < 1e-6 else f"{100 * (ours[name] / corrected - 1):+6.2f}%"
        rows.append(f"{key:14s} {name:24s} {corrected:9.4f} {ours[name]:9.4f} {error:>8s} "
                    f"{published:9.4f}")
    return rows


def plot(key: str, description: str, traj, variants: dict, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.4), layout="constrained")
    axes = fig.subplots(1, 4)
    styles = {"corrected": ("tab:blue", "-"), "published": ("tab:gray", ":")}
    for name, (colour, style) in styles.items():
        s = {k: np.asarray(v) for k, v in variants[name]["series"].items()}
        label = f"PVS {name}"
        axes[0].plot(s["x"], s["y"], style, color=colour, label=label)
        axes[1].plot(s["t"], np.hypot(s["u"], s["v"]), style, color=colour)
        axes[2].plot(s["t"], s["r"], style, color=colour)
        if name == "corrected":
            axes[3].plot(s["t"], s["thrust_port"], style, color=colour)
            axes[3].plot(s["t"], s["thrust_stbd"], "--", color=colour)
    ours = "tab:orange"
    axes[0].plot(traj.x_cg, traj.y_cg, color=ours, lw=1.2, label="usv-mujoco otter")
    axes[1].plot(traj.t, traj.speed_cg, color=ours, lw=1.2)
    axes[2].plot(traj.t, traj.r, color=ours, lw=1.2)
    axes[3].plot(traj.t, traj.thrust[:, 0], color=ours, lw=1.2, label="port")
    axes[3].plot(traj.t, traj.thrust[:, 1], "--", color=ours, lw=1.2, label="starboard")
    axes[0].set_aspect("equal", adjustable="datalim")
    for ax, (xlabel, ylabel) in zip(axes, [("x east (m)", "y north (m)"),
                                           ("t (s)", "CG speed (m/s)"),
                                           ("t (s)", "yaw rate (rad/s)"),
                                           ("t (s)", "thrust per propeller (N)")], strict=True):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    axes[3].set_xlim(0, min(3.0, traj.t[-1]))
    axes[0].legend(fontsize=7)
    axes[3].legend(fontsize=7)
    fig.suptitle(f"{key}: {description}", fontsize=10)
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=100)
    atomic_write_bytes(path, png.getvalue())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=EXAMPLES, help="where the PNGs go")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    reference = json.loads(REFERENCE.read_text())
    otter = VesselParams.preset("otter")
    print(f"{'manoeuvre':14s} {'figure (CG)':24s} {'PVS corr.':>9s} {'ours':>9s} {'error':>8s} "
          f"{'PVS publ.':>9s}")
    for key, manoeuvre in reference["manoeuvres"].items():
        traj = run(otter, manoeuvre, reference["sample_s"])
        print("\n".join(figure_rows(key, traj, manoeuvre["variants"])))
        path = args.out / f"pvs_{key}.png"
        plot(key, manoeuvre["description"], traj, manoeuvre["variants"], path)
        print(f"{'':14s} plot: {path}")


if __name__ == "__main__":
    main()
