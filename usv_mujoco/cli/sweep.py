"""``usv-mujoco sweep``: robustness or maneuvering studies over the vessel, the current, the wind
and the sea."""

from __future__ import annotations

import argparse
import contextlib
import shlex
import sys
from collections.abc import Iterator
from pathlib import Path

from usv_mujoco.cli.common import (
    EPISODES,
    SEED,
    WORKERS,
    check_args,
    comma_list,
    example,
    policy_sources,
)
from usv_mujoco.experiments.methods.loaders import LAYOUTS
from usv_mujoco.experiments.runs.backends import BACKENDS
from usv_mujoco.experiments.sweeps.spec import STUDIES
from usv_mujoco.vessel.params import VesselParams

DESCRIPTION = """\
Vary the vessel's coefficients (mass, inertia, added mass, drag, ...), the current, the wind
and the sea, and at every point either evaluate methods (robustness: policies trained on the
base vessel, or retrained at the point) or measure maneuvering figures (physics only: turning
circle, zig-zag, stopping on calm water; a straight run's drift angle and speed loss in the
point's wind).

Each point is stored in DIR/points/ as it completes: a rerun of the same command computes only
the points not stored yet. The results go to DIR/results.csv, results.json and a plot. Policies
of a group of seeds trained together (train --seeds) are swept seed by seed, each into
DIR/seed-<s>/. Sweeps evaluate under the default profile."""


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "sweep", help="robustness or maneuvering over vessel, current, wind and sea",
        description=DESCRIPTION,
        epilog=example("usv-mujoco sweep --axis mass=0.5x,1x,2x --axis current=0,0.2 "
                       "--methods ensemble,astar_orca --out sweeps/mass",
                       "usv-mujoco sweep --study maneuvering --axis linear_damping.sway=0.5x,2x "
                       "--out sweeps/drag"))
    parser.add_argument("--study", choices=STUDIES, default="robustness",
                        help="evaluate methods per point, or physics-only maneuvering figures")
    parser.add_argument("--preset", choices=VesselParams.presets(), default="paper",
                        help="base vessel")
    parser.add_argument("--axis", action="append", required=True, metavar="PATH=V1,V2,...",
                        help="swept parameter, repeatable: absolute values or multipliers of "
                             "the base (mass=0.5x,1x,2x, added_mass.sway=0,41, current=0,0.2 "
                             "m/s flowing east, wind_speed=0,5 m/s, wave_height=0,0.15 m)")
    parser.add_argument("--methods", type=comma_list, default=None, metavar="M1,M2,...",
                        help="comma-separated methods (robustness; default: ensemble)")
    parser.add_argument("--episodes", type=int, default=200,
                        help=f"episodes per method and point, 1 to {EPISODES[1]}")
    parser.add_argument("--seed", type=int, default=0,
                        help=f"evaluation seed, 0 to {SEED[1]}: every point meets the same "
                             f"scenes (maneuvering: the straight run's gusts)")
    parser.add_argument("--task", default="path_planning", help="suite task (robustness)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="sweep directory (points/, results.*)")
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="where the points run: local processes or a Ray cluster")
    parser.add_argument("--ray-address", default=None,
                        help="with --backend ray: the cluster to join (default: start a local "
                             "Ray)")
    parser.add_argument("--workers", type=int, default=None,
                        help="points run at once (default: all cores)")
    parser.add_argument("--one-at-a-time", action="store_true",
                        help="vary each axis alone around the base instead of the full grid")
    parser.add_argument("--retrain", action="store_true",
                        help="retrain the needed policies at every point first")
    parser.add_argument("--retrain-episodes", type=int, default=None,
                        help="with --retrain: training episodes per retrained method "
                             "(default: the paper's budget)")
    parser.add_argument("--policies", default=None, metavar="DIR",
                        help=f"policies trained on the base vessel under the default profile "
                             f"(default: the shipped ones): {LAYOUTS}")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run, interrupted=interrupted)


def run(args: argparse.Namespace) -> int:
    """Run ``usv-mujoco sweep``: 0 when every point succeeded, 1 when some failed.

    Bad input raises ValueError (the CLI prints it on one line and exits 2).
    """
    from usv_mujoco.experiments.sweeps import SweepSpec

    check_args(args, seed=SEED, episodes=EPISODES, workers=WORKERS, retrain_episodes=EPISODES)
    if args.study == "maneuvering" and args.methods is not None:
        raise ValueError("the maneuvering study evaluates no methods; drop --methods")
    if args.retrain_episodes is not None and not args.retrain:
        raise ValueError("--retrain-episodes needs --retrain")
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    sources = policy_sources(args.policies)
    specs = [(seed, SweepSpec(
        axes=tuple(args.axis), study=args.study, preset=args.preset,
        methods=tuple(args.methods or ("ensemble",)), episodes=args.episodes, seed=args.seed,
        task=args.task, one_at_a_time=args.one_at_a_time, retrain=args.retrain,
        retrain_episodes=args.retrain_episodes, policies_dir=policies,
    )) for seed, policies in sources]
    check_points(specs[0][1])
    for _, spec in specs:
        _check_policies(spec)
    failed = False
    for seed, spec in specs:
        out = Path(args.out) if seed is None else Path(args.out) / f"seed-{seed}"
        failed |= _sweep(args, spec, out)
    return 1 if failed else 0


def _sweep(args: argparse.Namespace, spec, out: Path) -> bool:
    """Run one sweep into ``out`` and print its table; True if some point failed."""
    from usv_mujoco.experiments.sweeps import format_table, run_sweep

    result = run_sweep(spec, out, backend=args.backend, workers=args.workers,
                       ray_address=args.ray_address, progress=not args.quiet)
    print(format_table(spec, result.records))
    print(f"{len(result.computed)} point(s) computed, "
          f"{len(result.records) - len(result.computed)} stored; results in {result.csv_path}, "
          f"{result.json_path}" + (f", {result.plot_path}" if result.plot_path else ""))
    for point, record in zip(spec.points(), result.records, strict=True):
        if not record.outcome.ok:
            print(f"usv-mujoco sweep: point {point.label} failed: {record.outcome.error}",
                  file=sys.stderr)
    return bool(result.failed)


def check_points(spec) -> None:
    """Raise ValueError naming the first point whose vessel's physics blows up in a short hard
    turn from speed (in its current): finite but absurd values are refused before any point
    runs, instead of failing at every run of the sweep."""
    from dm_control.rl.control import PhysicsError

    from usv_mujoco.vessel.simulate import simulate

    base = spec.base
    for point in spec.points():
        vessel = point.vessel(base)
        try:
            with _mujoco_warnings_silenced():
                simulate(vessel, (vessel.max_thrust_forward, -vessel.max_thrust_reverse), 2.0,
                         initial_velocity=(base.top_speed, 0.0, 0.0),
                         current=point.current() or (0.0, 0.0))
        except PhysicsError as err:
            raise ValueError(f"sweep point {point.label}: the vessel's physics blows up in a "
                             f"hard turn ({err}); give values nearer the base vessel's") from None


@contextlib.contextmanager
def _mujoco_warnings_silenced() -> Iterator[None]:
    """MuJoCo's warnings (printed, and logged to MUJOCO_LOG.TXT in the working directory) are
    dropped while the block runs: a point that blows up is reported as one error instead."""
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _check_policies(spec) -> None:
    """Load the policies a robustness sweep evaluates without retraining: a missing or
    mismatched one fails here, before any directory is made."""
    from agents.saved_policy import PolicyLoadError
    from usv_mujoco.experiments.methods import loaders, registry

    if spec.study != "robustness" or spec.retrain:
        return
    for method in spec.methods:
        try:
            registry.load_policy(method, spec.policies_dir, seed=spec.seed, vessel=spec.base)
        except PolicyLoadError as err:
            if loaders.OTHER_PROFILE not in str(err):
                raise
            raise ValueError(f"policy {err.directory} was trained under another profile or "
                             f"levers than the default's, and sweeps evaluate under the "
                             f"default profile: give --policies trained under it") from None


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """Finished points are stored one file each; a rerun computes only the others."""
    return (f"finished points are stored in {args.out}/points; rerun the same command to "
            f"compute the rest: {shlex.join(['usv-mujoco', *args.argv])}")
