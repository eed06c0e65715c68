"""``usv-mujoco reproduce``: the main job (tables, plots, replays)."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from usv_mujoco.cli.common import EPISODES, SEED, SEEDS_MAX, WORKERS, check_args, example
from usv_mujoco.experiments.methods.registry import PROFILES
from usv_mujoco.experiments.runs.backends import BACKENDS, default_workers
from usv_mujoco.experiments.runs.seeds import DEFAULT_TRAINING_SEEDS

DESCRIPTION = """\
The main job: evaluate every method on path_planning and on the beyond-the-paper variants, and
write the paper's tables, the plots, HTML replays and report.md into one directory.

By default it evaluates the shipped policies (a few minutes). With --train it first trains
every method from scratch with several seeds, ships each method's best-validated seed, and
reports the spread across seeds. Each finished piece is stored with the digests of what it
used: a rerun of the same command (after an interrupt, or with more options) redoes only what
is missing or changed."""


def add_parser(commands) -> None:
    reproduce = commands.add_parser(
        "reproduce", help="the main job: tables, plots, replays", description=DESCRIPTION,
        epilog=example("usv-mujoco reproduce --out report",
                       "usv-mujoco reproduce --train --training-seeds 3 --out trained"))
    reproduce.add_argument("--out", required=True, metavar="DIR",
                           help="report directory (reused on rerun)")
    reproduce.add_argument("--train", action="store_true",
                           help="train every method from scratch first")
    reproduce.add_argument("--episodes", type=int, default=1000,
                           help="evaluation episodes on path_planning")
    reproduce.add_argument("--variant-episodes", type=int, default=200,
                           help="evaluation episodes on each beyond-the-paper variant")
    reproduce.add_argument("--training-seeds", type=int, default=None,
                           help=f"with --train: train each method with K seeds (default "
                                f"{DEFAULT_TRAINING_SEEDS}) and ship its best-validated one")
    reproduce.add_argument("--backend", choices=BACKENDS, default="local",
                           help="with --train: where the training jobs run")
    reproduce.add_argument("--ray-address", default=None,
                           help="with --backend ray: the cluster (default: a local Ray)")
    reproduce.add_argument("--train-episodes", type=int, default=None,
                           help="with --train: episodes per method (default: the paper's)")
    reproduce.add_argument("--validation-episodes", type=int, default=None,
                           help="with --train: greedy episodes per validation check")
    reproduce.add_argument("--seed", type=int, default=0,
                           help=f"evaluation seed (and first training seed), 0 to {SEED[1]}")
    reproduce.add_argument("--workers", type=int, default=default_workers(),
                           help="worker processes (default: all cores)")
    reproduce.add_argument("--replays", type=int, default=1,
                           help="HTML replays of the first K episodes per method")
    reproduce.add_argument("--profile", choices=list(PROFILES), default="default",
                           help="the readings of the paper to train and evaluate under "
                                "(README: the profiles' table)")
    reproduce.add_argument("--no-ablations", action="store_true",
                           help="with --train: skip the one-switch variants of the ensemble")
    reproduce.add_argument("--levers", action="store_true",
                           help="with --train: also train the ensemble at each value of each "
                                "lever (minimum time in control, sub-agents' budget); "
                                "validation chooses")
    reproduce.add_argument("--compare", default=None, metavar="DIR",
                           help="lead the report with the across-seed results of another "
                                "profile's reproduce --train run in DIR too")
    reproduce.add_argument("--quiet", action="store_true", help="no progress bars")
    reproduce.set_defaults(run=run, interrupted=interrupted)


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.paper.reproduce import ReproduceConfig, command_line
    from usv_mujoco.experiments.paper.reproduce import run as reproduce

    check_args(args, seed=SEED, episodes=EPISODES, variant_episodes=EPISODES,
               train_episodes=EPISODES, validation_episodes=EPISODES, workers=WORKERS,
               replays=(0, args.episodes), training_seeds=(1, SEEDS_MAX))
    if not args.train:
        for flag in ("training_seeds", "train_episodes", "validation_episodes", "ray_address"):
            if getattr(args, flag) is not None:
                raise ValueError(f"--{flag.replace('_', '-')} needs --train")
        for flag in ("no_ablations", "levers"):
            if getattr(args, flag):
                raise ValueError(f"--{flag.replace('_', '-')} needs --train")
        if args.backend != "local":
            raise ValueError(f"--backend {args.backend} needs --train (only training runs "
                             f"there)")
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    if args.levers and args.no_ablations:
        raise ValueError("--levers are reported among the ablations: drop --no-ablations")
    report = reproduce(ReproduceConfig(
        out=Path(args.out), episodes=args.episodes, variant_episodes=args.variant_episodes,
        seed=args.seed, train=args.train, train_episodes=args.train_episodes,
        workers=args.workers, replays=args.replays, progress=not args.quiet,
        validation_episodes=args.validation_episodes, command=command_line(args.argv),
        training_seeds=args.training_seeds, backend=args.backend, ray_address=args.ray_address,
        profile=args.profile, ablations=not args.no_ablations, levers=args.levers,
        compare=Path(args.compare) if args.compare else None,
    ))
    print(f"report: {report}")
    return 0


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """Finished pieces (and training checkpoints) are reused by a rerun."""
    return (f"finished pieces in {args.out} are kept (training resumes from its checkpoints); "
            f"rerun the same command to continue: {shlex.join(['usv-mujoco', *args.argv])}")
