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
        validation_episodes=args.validation_episodes,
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
    from usv_mujoco.evaluation import evaluate, evaluation_seed, format_table
    from usv_mujoco.render._files import check_target
    from usv_mujoco.report import write_json

    if args.json:
        check_target(args.json)  # fail before the evaluation, not after it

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
        out.mkdir(parents=True, exist_ok=True)
        for method in args.methods:
            for i in range(args.replays):
                path = out / f"{args.task}_{method}_episode{i}.html"
                seed = evaluation_seed(args.seed, i)
                replay_to_html(method, args.task, seed, path, args.policies)
                print(f"replay: {path}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from usv_mujoco.reproduce import ReproduceConfig, command_line, run

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    report = run(ReproduceConfig(
        out=Path(args.out), episodes=args.episodes, variant_episodes=args.variant_episodes,
        seed=args.seed, train=args.train, train_episodes=args.train_episodes,
        workers=args.workers, replays=args.replays, progress=not args.quiet,
        validation_episodes=args.validation_episodes, command=command_line(args.argv),
    ))
    print(f"report: {report}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from usv_mujoco.evaluation import evaluation_seed
    from usv_mujoco.render import html_from_npz, replay_to_html

    if args.from_npz:
        path = html_from_npz(args.from_npz, args.out)
        print(f"replay: {path}")
        return 0
    if not args.method:
        raise ValueError("give --method (or --from a saved .npz recording)")
    scene_seed = evaluation_seed(args.seed, args.episode)
    recording = replay_to_html(args.method, args.task, scene_seed, args.out, args.policies)
    if args.save_npz:
        recording.save_npz(args.save_npz)
    outcome = "success" if recording.flags.get("success") else "no success"
    print(f"replay: {args.out} ({recording.steps} steps, {outcome})")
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
    train.add_argument("--validation-episodes", type=int, default=None,
                       help="greedy episodes per validation check (default: 100)")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=_train)

    from usv_mujoco.evaluation import default_workers
    from usv_mujoco.methods import EVALUATION_METHODS

    evaluate = commands.add_parser("evaluate", help="run methods on the same seeded episodes")
    evaluate.add_argument(
        "--methods", type=_methods_list,
        default=["ensemble", "linear_voting", "rank_voting", "per_ddqn", "dueling_dqn",
                 "astar_orca"],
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

    reproduce = commands.add_parser("reproduce", help="the main job: tables, plots, replays")
    reproduce.add_argument("--out", required=True, help="report directory (reused on rerun)")
    reproduce.add_argument("--train", action="store_true",
                           help="train every method from scratch first")
    reproduce.add_argument("--episodes", type=int, default=1000,
                           help="evaluation episodes on path_planning")
    reproduce.add_argument("--variant-episodes", type=int, default=200,
                           help="evaluation episodes on each beyond-the-paper variant")
    reproduce.add_argument("--train-episodes", type=int, default=None,
                           help="with --train: episodes per method (default: the paper's)")
    reproduce.add_argument("--validation-episodes", type=int, default=None,
                           help="with --train: greedy episodes per validation check")
    reproduce.add_argument("--seed", type=int, default=0)
    reproduce.add_argument("--workers", type=int, default=default_workers())
    reproduce.add_argument("--replays", type=int, default=1,
                           help="HTML replays of the first K episodes per method")
    reproduce.add_argument("--quiet", action="store_true", help="no progress bars")
    reproduce.set_defaults(run=_reproduce)

    replay = commands.add_parser("replay", help="write a self-contained HTML replay (meshcat)")
    replay.add_argument("--method", choices=EVALUATION_METHODS,
                        help="who drives; 'random' needs no policies")
    replay.add_argument("--task", default="path_planning")
    replay.add_argument("--seed", type=int, default=0,
                        help="evaluation seed; with --episode the same scene evaluate used")
    replay.add_argument("--episode", type=int, default=0)
    replay.add_argument("--out", required=True, help="HTML file to write")
    replay.add_argument("--policies", default=None)
    replay.add_argument("--save-npz", default=None, help="also save the recording here")
    replay.add_argument("--from", dest="from_npz", default=None,
                        help="render a saved .npz recording instead of playing an episode")
    replay.set_defaults(run=_replay)

    from usv_mujoco.study import add_sweep_arguments

    add_sweep_arguments(commands.add_parser(
        "sweep", help="inertia/drag/current sensitivity: robustness or maneuvering studies"))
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
