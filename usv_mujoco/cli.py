"""The ``usv-mujoco`` command: train, evaluate, reproduce, replay, sweep.

Errors from bad input (``ValueError``, missing files, bad policies) become one line on stderr
and exit status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from agents.checkpoint import CheckpointError
from agents.policy import PolicyLoadError
from agents.training import episode_seed


def _train(args: argparse.Namespace) -> int:
    from usv_mujoco.methods import train_method

    manifest = train_method(
        args.method,
        args.out,
        episodes=args.episodes,
        seed=args.seed,
        resume=args.resume,
        policies_dir=args.policies,
        progress=not args.quiet,
        checkpoint_every=args.checkpoint_every,
        command=shlex.join(["usv-mujoco", *args.argv]),
    )
    print(
        f"{args.method}: {manifest['episodes']} episodes, final training success "
        f"{manifest['final_training_success']:.3f}; policy in {args.out}/policy"
    )
    return 0


def _methods_list(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError("give at least one method")
    return names


def _evaluate(args: argparse.Namespace) -> int:
    from usv_mujoco.evaluation import evaluate, format_table
    from usv_mujoco.report import write_json

    report, results = evaluate(
        args.methods,
        episodes=args.episodes,
        seed=args.seed,
        task=args.task,
        workers=args.workers,
        policies_dir=args.policies,
        progress=not args.quiet,
    )
    print(format_table(report))
    if args.json:
        write_json(args.json, report)
    if args.replays:
        from usv_mujoco.render import replay_to_html

        out = Path(args.replay_dir)
        for method in args.methods:
            for i in range(args.replays):
                path = out / f"{args.task}_{method}_episode{i}.html"
                replay_to_html(method, args.task, episode_seed(args.seed, i), path, args.policies)
                print(f"replay: {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from usv_mujoco.methods import TRAINING

    parser = argparse.ArgumentParser(prog="usv-mujoco", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)

    train = commands.add_parser("train", help="train one method with PER-DDQN / dueling DQN")
    train.add_argument("--method", required=True, choices=sorted(TRAINING))
    train.add_argument("--episodes", type=int, default=None,
                       help="training episodes (default: the paper's budget for the method)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--out", required=True, help="run directory (metrics, checkpoint, policy)")
    train.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    train.add_argument("--policies", default=None,
                       help="directory of trained sub-agents for the ensemble "
                            "(default: the shipped policies)")
    train.add_argument("--checkpoint-every", type=int, default=25, help="episodes")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=_train)

    from usv_mujoco.evaluation import default_workers
    from usv_mujoco.methods import EVALUATION_METHODS

    evaluate = commands.add_parser("evaluate", help="run methods on the same seeded episodes")
    evaluate.add_argument(
        "--methods", type=_methods_list,
        default=[m for m in EVALUATION_METHODS if m != "random"],
        help=f"comma-separated, from {','.join(EVALUATION_METHODS)}",
    )
    evaluate.add_argument("--episodes", type=int, default=1000)
    evaluate.add_argument("--seed", type=int, default=0)
    evaluate.add_argument("--task", default="path_planning", help="any usv suite task")
    evaluate.add_argument("--json", default=None, help="write the report to this JSON file")
    evaluate.add_argument("--policies", default=None, help="policy directory (default: shipped)")
    evaluate.add_argument("--workers", type=int, default=default_workers(),
                          help="worker processes (default: all cores)")
    evaluate.add_argument("--replays", type=int, default=0,
                          help="also write HTML replays of the first K episodes per method")
    evaluate.add_argument("--replay-dir", default="replays", help="where replays go")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(run=_evaluate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError, FileExistsError, CheckpointError,
            PolicyLoadError) as exc:
        print(f"usv-mujoco {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
