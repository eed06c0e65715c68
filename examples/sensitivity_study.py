"""Sensitivity of the paper vessel to its coefficients: maneuvering figures, then robustness.

Part 1 (physics only, seconds): every coefficient that shapes the maneuvers is halved and
doubled one at a time; the four maneuvering figures are tabulated as changes from the base
vessel and plotted against the multiplier (``examples/maneuvering_sensitivity.png``).

Part 2 (only when trained policies are shipped, ``assets/policies/ensemble/manifest.json``):
the ensemble, trained on the base vessel, is evaluated on vessels with mass and sway added
mass from a quarter to four times the base, one at a time (``examples/robustness_sensitivity.png``).

    python examples/sensitivity_study.py [--out DIR] [--episodes N] [--workers N]
"""

from __future__ import annotations

import argparse
import io
import tempfile
from pathlib import Path

from usv_mujoco.experiments import sweeps
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.experiments.sweeps.plots import axis_slice
from usv_mujoco.experiments.sweeps.tables import MANEUVERING_METRICS
from usv_mujoco.io import atomic_write_bytes

EXAMPLES = Path(__file__).resolve().parent
MULTIPLIERS = "0.5x,1x,2x"
MANEUVERING_PATHS = (
    "mass", "yaw_inertia", "cg_x", "added_mass.sway", "added_mass.yaw", "linear_damping.surge",
    "linear_damping.yaw", "quadratic_damping.yaw", "crossflow_drag_coefficient",
    "thruster_time_constant",
)
ROBUSTNESS_PATHS = ("mass", "added_mass.sway")
ROBUSTNESS_MULTIPLIERS = "0.25x,0.5x,1x,2x,4x"
SHORT = {
    "top_speed_m_s": "top speed",
    "turning_diameter_m": "turning diam.",
    "stopping_distance_m": "stop dist.",
    "zigzag_overshoot_deg": "overshoot",
}
LABELS = {
    "top_speed_m_s": "top speed (m/s)",
    "turning_diameter_m": "turning diameter (m)",
    "stopping_distance_m": "stopping distance (m)",
    "zigzag_overshoot_deg": "10/10 zig-zag overshoot (deg)",
}


def relative_table(result: sweeps.SweepResult) -> tuple[str, dict[str, dict[float, dict]]]:
    """Figures at every multiplier of every path, and a table of % changes from the base."""
    rows = sweeps.result_rows(result.spec, result.records)
    axes = result.spec.resolved_axes
    base_row = next(r for r in rows if all(r[a.path] == a.base for a in axes))
    by_path: dict[str, dict[float, dict]] = {}
    for axis in axes:
        kept, _ = axis_slice(rows, axes, axis)
        by_path[axis.path] = {r[axis.path] / axis.base: r for r in kept}
    header = f"{'parameter':24s}" + "".join(f"{SHORT[m] + ' 0.5x / 2x':>26s}"
                                           for m in MANEUVERING_METRICS)
    lines = [header]
    for path, curve in by_path.items():
        cells = []
        for metric in MANEUVERING_METRICS:
            base = base_row[metric]
            low, high = (curve[k][metric] for k in (0.5, 2.0))
            cells.append(f"{100 * (low / base - 1):+10.1f}% / {100 * (high / base - 1):+8.1f}%")
        lines.append(f"{path:24s}" + "".join(f"{c:>26s}" for c in cells))
    base = ", ".join(f"{m} {base_row[m]:.3f}" for m in MANEUVERING_METRICS)
    lines.append(f"base vessel: {base}")
    return "\n".join(lines), by_path


def plot_relative(by_path: dict[str, dict[float, dict]], path: Path) -> None:
    """One panel per figure, one line per parameter, against the multiplier (log scale)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 3.6), layout="constrained")
    panels = fig.subplots(1, len(MANEUVERING_METRICS))
    for ax, metric in zip(panels, MANEUVERING_METRICS, strict=True):
        for name, curve in by_path.items():
            ks = sorted(curve)
            ax.plot(ks, [curve[k][metric] for k in ks], marker="o", label=name)
        ax.set_xscale("log", base=2)
        ax.set_xticks([0.5, 1, 2], ["0.5x", "1x", "2x"])
        ax.set_xlabel("parameter multiplier")
        ax.set_ylabel(LABELS[metric])
        if metric == "zigzag_overshoot_deg":
            ax.set_yscale("log")
    panels[0].legend(fontsize=7)
    fig.suptitle("Paper vessel: maneuvering figures with one coefficient halved or doubled")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="sweep directory (default: a temporary one)")
    parser.add_argument("--episodes", type=int, default=50, help="robustness episodes per point")
    parser.add_argument("--workers", type=int, default=None, help="points run at once")
    args = parser.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="usv-sensitivity-"))

    spec = sweeps.SweepSpec(tuple(f"{p}={MULTIPLIERS}" for p in MANEUVERING_PATHS),
                           study="maneuvering", one_at_a_time=True)
    result = sweeps.run_sweep(spec, out / "maneuvering", workers=args.workers)
    table, by_path = relative_table(result)
    print(table)
    plot_relative(by_path, EXAMPLES / "maneuvering_sensitivity.png")
    print(f"plot: {EXAMPLES / 'maneuvering_sensitivity.png'}; sweep in {out / 'maneuvering'}")

    if not (default_policies_dir() / "ensemble" / "manifest.json").exists():
        print("no shipped ensemble policy: skipping the robustness sweep")
        return
    spec = sweeps.SweepSpec(tuple(f"{p}={ROBUSTNESS_MULTIPLIERS}" for p in ROBUSTNESS_PATHS),
                           methods=("ensemble",), episodes=args.episodes, one_at_a_time=True)
    result = sweeps.run_sweep(spec, out / "robustness", workers=args.workers)
    print(sweeps.format_table(result.spec, result.records))
    if result.plot_path is not None:
        atomic_write_bytes(EXAMPLES / "robustness_sensitivity.png", result.plot_path.read_bytes())
        print(f"plot: {EXAMPLES / 'robustness_sensitivity.png'}")
    if result.failed:
        raise SystemExit(f"{len(result.failed)} point(s) failed; see {out / 'robustness'}")


if __name__ == "__main__":
    main()
