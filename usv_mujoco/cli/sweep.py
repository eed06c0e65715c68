"""``usv-mujoco sweep``: inertia/drag/current sensitivity, robustness or maneuvering studies."""

from __future__ import annotations

import argparse
import shlex
import sys

from usv_mujoco.cli.common import SEED, check_args, comma_list
from usv_mujoco.experiments.runs.backends import BACKENDS
from usv_mujoco.experiments.sweeps.spec import STUDIES
from usv_mujoco.vessel.params import VesselParams


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "sweep", help="inertia/drag/current sensitivity: robustness or maneuvering studies")
    parser.add_argument("--study", choices=STUDIES, default="robustness",
                        help="evaluate methods per point, or physics-only maneuvering figures")
    parser.add_argument("--preset", choices=VesselParams.presets(), default="paper",
                        help="base vessel")
    parser.add_argument("--axis", action="append", required=True, metavar="PATH=V1,V2,...",
                        help="swept parameter, repeatable: absolute values or multipliers of "
                             "the base (mass=0.5x,1x,2x, added_mass.sway=0,41, current=0,0.2 "
                             "m/s flowing east)")
    parser.add_argument("--methods", type=comma_list, default=None,
                        help="comma-separated methods (robustness; default: ensemble)")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per method and point")
    parser.add_argument("--seed", type=int, default=0, help=f"0 to {SEED[1]}")
    parser.add_argument("--task", default="path_planning", help="suite task (robustness)")
    parser.add_argument("--out", required=True, help="sweep directory (points/, results.*)")
    parser.add_argument("--backend", choices=BACKENDS, default="local")
    parser.add_argument("--ray-address", default=None,
                        help="Ray cluster to join (default: start a local Ray)")
    parser.add_argument("--workers", type=int, default=None,
                        help="points run at once (default: all cores)")
    parser.add_argument("--one-at-a-time", action="store_true",
                        help="vary each axis alone around the base instead of the full grid")
    parser.add_argument("--retrain", action="store_true",
                        help="retrain the needed policies at every point first")
    parser.add_argument("--retrain-episodes", type=int, default=None,
                        help="training episodes per retrained method (default: paper budget)")
    parser.add_argument("--policies", default=None,
                        help="policies trained on the base vessel (default: shipped)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run, interrupted=interrupted)


def run(args: argparse.Namespace) -> int:
    """Run ``usv-mujoco sweep``: 0 when every point succeeded, 1 when some failed.

    Bad input raises ValueError (the CLI prints it on one line and exits 2).
    """
    from usv_mujoco.experiments.sweeps import SweepSpec, format_table, run_sweep

    check_args(args, seed=SEED, episodes=(1, None), workers=(1, None),
               retrain_episodes=(1, None))
    if args.study == "maneuvering" and args.methods is not None:
        raise ValueError("the maneuvering study evaluates no methods; drop --methods")
    spec = SweepSpec(
        axes=tuple(args.axis), study=args.study, preset=args.preset,
        methods=tuple(args.methods or ("ensemble",)), episodes=args.episodes, seed=args.seed,
        task=args.task, one_at_a_time=args.one_at_a_time, retrain=args.retrain,
        retrain_episodes=args.retrain_episodes, policies_dir=args.policies,
    )
    result = run_sweep(spec, args.out, backend=args.backend, workers=args.workers,
                       ray_address=args.ray_address, progress=not args.quiet)
    print(format_table(spec, result.records))
    print(f"{len(result.computed)} point(s) computed, "
          f"{len(result.records) - len(result.computed)} stored; results in {result.csv_path}, "
          f"{result.json_path}" + (f", {result.plot_path}" if result.plot_path else ""))
    for point, record in zip(spec.points(), result.records, strict=True):
        if not record.outcome.ok:
            print(f"usv-mujoco sweep: point {point.label} failed: {record.outcome.error}",
                  file=sys.stderr)
    return 1 if result.failed else 0


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """Finished points are stored one file each; a rerun computes only the others."""
    return (f"finished points are stored in {args.out}/points; rerun the same command to "
            f"compute the rest: {shlex.join(['usv-mujoco', *args.argv])}")
