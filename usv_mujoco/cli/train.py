"""``usv-mujoco train``: train one method with PER-DDQN / dueling DQN."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from usv_mujoco.cli.common import SEED, check_args
from usv_mujoco.experiments.registry import TRAINABLE


def add_parser(commands) -> None:
    train = commands.add_parser("train", help="train one method with PER-DDQN / dueling DQN")
    train.add_argument("--method", required=True, choices=sorted(TRAINABLE))
    train.add_argument("--episodes", type=int, default=None,
                       help="training episodes (default: the paper's budget for the method)")
    train.add_argument("--seed", type=int, default=0, help=f"0 to {SEED[1]}")
    train.add_argument("--out", required=True, help="run directory (metrics, checkpoint, policy)")
    train.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    train.add_argument("--policies", default=None,
                       help="directory of trained sub-agents for the ensemble "
                            "(default: the shipped policies)")
    train.add_argument("--checkpoint-every", type=int, default=25,
                       help="episodes (0: only at the end and when interrupted)")
    train.add_argument("--validation-episodes", type=int, default=None,
                       help="greedy episodes per validation check (default: 100)")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=run, interrupted=interrupted)


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.training import train_method

    check_args(args, seed=SEED, episodes=(1, None), checkpoint_every=(0, None),
               validation_episodes=(1, None))
    checkpoint = Path(args.out) / "checkpoint.pt"
    if checkpoint.exists() and not args.resume:
        raise FileExistsError(f"{checkpoint} exists: pass --resume to continue that run, or use "
                              "another --out")
    manifest = train_method(
        args.method,
        args.out,
        episodes=args.episodes,
        seed=args.seed,
        resume=args.resume,
        policies_dir=args.policies,
        progress=not args.quiet,
        checkpoint_every=args.checkpoint_every,
        validation_episodes=args.validation_episodes,
        command=shlex.join(["usv-mujoco", *args.argv]),
    )
    print(
        f"{args.method}: {manifest['episodes']} episodes, final training success "
        f"{manifest['final_training_success']:.3f}; policy in {args.out}/policy"
    )
    return 0


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """What an interrupted run saved, and the command that continues it."""
    from agents.training import TrainingInterrupted

    resume = shlex.join(["usv-mujoco", *args.argv, *([] if args.resume else ["--resume"])])
    if isinstance(interrupt, TrainingInterrupted):
        return (f"checkpoint saved: {interrupt.checkpoint} ({interrupt.episodes} episodes "
                f"done); resume with: {resume}")
    if (Path(args.out) / "checkpoint.pt").exists():
        return f"the last checkpoint in {args.out} is kept; resume with: {resume}"
    return "no checkpoint was written"
