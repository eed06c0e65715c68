"""``usv-mujoco train``: train one method with PER-DDQN / dueling DQN, one seed or several
together (``--seeds 0,1,2``: one process, one batch of environments, one batched learner,
a complete run directory per seed in ``DIR/seed-<s>/``)."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from usv_mujoco.cli.common import SEED, check_args
from usv_mujoco.experiments.methods.registry import PROFILES, TRAINABLE
from usv_mujoco.suite.batch import is_seed


def add_parser(commands) -> None:
    train = commands.add_parser("train", help="train one method with PER-DDQN / dueling DQN")
    train.add_argument("--method", required=True, choices=sorted(TRAINABLE))
    train.add_argument("--episodes", type=int, default=None,
                       help="training episodes (default: the paper's budget for the method)")
    seeds = train.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=None,
                       help=f"0 to {SEED[1]} (default 0); the run lives in DIR itself")
    seeds.add_argument("--seeds", type=seed_list, default=None,
                       help="comma-separated seeds trained together, each in DIR/seed-<s>")
    train.add_argument("--out", required=True, metavar="DIR",
                       help="run directory (metrics, checkpoint, policy)")
    train.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    train.add_argument("--policies", default=None,
                       help="directory of trained sub-agents for the ensemble (default: the "
                            "shipped policies); with --seeds, seed s reads DIR/seed-<s>/ where "
                            "that exists")
    train.add_argument("--checkpoint-every", type=int, default=25,
                       help="episodes (0: only at the end and when interrupted)")
    train.add_argument("--validation-episodes", type=int, default=None,
                       help="greedy episodes per validation check (default: 100)")
    train.add_argument("--profile", choices=list(PROFILES), default="default",
                       help="the readings of the paper to train under")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=run, interrupted=interrupted)


def seed_list(text: str) -> list[int]:
    """Comma-separated distinct seeds, each 0 to 2**32 - 1."""
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must be comma-separated integers, got {text!r}"
                                         ) from None
    if not seeds or len(set(seeds)) != len(seeds) or not all(map(is_seed, seeds)):
        raise argparse.ArgumentTypeError(f"seeds must be distinct integers from 0 to "
                                         f"{SEED[1]}, got {text!r}")
    return seeds


def _runs(args: argparse.Namespace):
    """The seed runs the arguments ask for (`SeedRun`s)."""
    from usv_mujoco.experiments.runs.training import SeedRun

    policies = Path(args.policies) if args.policies else None
    if args.seeds is None:
        return [SeedRun(0 if args.seed is None else args.seed, Path(args.out), policies)]
    per_seed = policies is not None and all((policies / f"seed-{s}").is_dir() for s in args.seeds)
    return [SeedRun(s, Path(args.out) / f"seed-{s}",
                    policies / f"seed-{s}" if per_seed else policies) for s in args.seeds]


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.runs.training import TrainingSetup, train_method

    check_args(args, seed=SEED, episodes=(1, None), checkpoint_every=(0, None),
               validation_episodes=(1, None))
    runs = _runs(args)
    for seed_run in runs:
        checkpoint = seed_run.out_dir / "checkpoint.pt"
        if checkpoint.exists() and not args.resume:
            raise FileExistsError(f"{checkpoint} exists: pass --resume to continue that run, or "
                                  "use another --out")
    manifests = train_method(args.method, runs, TrainingSetup(
        episodes=args.episodes, resume=args.resume, progress=not args.quiet,
        checkpoint_every=args.checkpoint_every, validation_episodes=args.validation_episodes,
        command=shlex.join(["usv-mujoco", *args.argv]), profile=PROFILES[args.profile],
    ))
    for seed_run, manifest in zip(runs, manifests, strict=True):
        print(f"{args.method} (seed {seed_run.seed}): {manifest['episodes']} episodes, final "
              f"training success {manifest['final_training_success']:.3f}; policy in "
              f"{seed_run.out_dir}/policy")
    return 0


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """What an interrupted run saved, and the command that continues it."""
    from agents.training import TrainingInterrupted

    resume = shlex.join(["usv-mujoco", *args.argv, *([] if args.resume else ["--resume"])])
    if isinstance(interrupt, TrainingInterrupted):
        if args.seeds is not None:
            return (f"checkpoints saved in {args.out}/seed-*/ (at least {interrupt.episodes} "
                    f"episodes each); resume with: {resume}")
        return (f"checkpoint saved: {interrupt.checkpoint} ({interrupt.episodes} episodes "
                f"done); resume with: {resume}")
    if args.seeds is not None and any(Path(args.out).glob("seed-*/checkpoint.pt")):
        return f"the last checkpoints in {args.out}/seed-*/ are kept; resume with: {resume}"
    if (Path(args.out) / "checkpoint.pt").exists():
        return f"the last checkpoint in {args.out} is kept; resume with: {resume}"
    return "no checkpoint was written"
