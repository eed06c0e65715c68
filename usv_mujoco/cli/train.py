"""``usv-mujoco train``: train one method with PER-DDQN / dueling DQN."""

from __future__ import annotations

import argparse
import shlex

from usv_mujoco.experiments.registry import TRAINABLE


def add_parser(commands) -> None:
    train = commands.add_parser("train", help="train one method with PER-DDQN / dueling DQN")
    train.add_argument("--method", required=True, choices=sorted(TRAINABLE))
    train.add_argument("--episodes", type=int, default=None,
                       help="training episodes (default: the paper's budget for the method)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--out", required=True, help="run directory (metrics, checkpoint, policy)")
    train.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    train.add_argument("--policies", default=None,
                       help="directory of trained sub-agents for the ensemble "
                            "(default: the shipped policies)")
    train.add_argument("--checkpoint-every", type=int, default=25, help="episodes")
    train.add_argument("--validation-episodes", type=int, default=None,
                       help="greedy episodes per validation check (default: 100)")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.training import train_method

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
