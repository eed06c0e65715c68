"""``usv-mujoco evaluate``: run methods on the same seeded episodes."""

from __future__ import annotations

import argparse

from usv_mujoco.cli.common import SEED, check_args, comma_list
from usv_mujoco.experiments.methods.registry import METHODS, PAPER_METHODS, PROFILES
from usv_mujoco.experiments.runs.backends import default_workers


def add_parser(commands) -> None:
    evaluate = commands.add_parser("evaluate", help="run methods on the same seeded episodes")
    evaluate.add_argument("--methods", type=comma_list, default=list(PAPER_METHODS),
                          help=f"comma-separated, from {','.join(METHODS)}")
    evaluate.add_argument("--episodes", type=int, default=1000)
    evaluate.add_argument("--seed", type=int, default=0, help=f"0 to {SEED[1]}")
    evaluate.add_argument("--task", default="path_planning", help="any usv suite task")
    evaluate.add_argument("--json", default=None, help="write the report to this JSON file")
    evaluate.add_argument("--policies", default=None, help="policy directory (default: shipped)")
    evaluate.add_argument("--workers", type=int, default=default_workers(),
                          help="worker processes (default: all cores)")
    evaluate.add_argument("--replays", type=int, default=0,
                          help="also write HTML replays of the first K episodes per method")
    evaluate.add_argument("--replay-dir", default="replays", help="where replays go")
    evaluate.add_argument("--profile", choices=list(PROFILES), default="default",
                          help="the readings of the paper the scenes and policies follow")
    evaluate.add_argument("--any-profile", action="store_true",
                          help="load policies trained under another profile (a deliberate "
                               "cross-profile study)")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(run=run, interrupted=interrupted)


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.runs.evaluation import PolicySource, evaluate, format_table
    from usv_mujoco.experiments.runs.rollout import evaluation_seed
    from usv_mujoco.io import check_target, make_dir, write_json

    check_args(args, seed=SEED, episodes=(1, None), workers=(1, None), replays=(0, None))
    if args.json:
        check_target(args.json)  # fail before the evaluation, not after it
    replay_dir = make_dir(args.replay_dir) if args.replays else None
    report, _ = evaluate(
        args.methods,
        episodes=args.episodes,
        seed=args.seed,
        task=args.task,
        workers=args.workers,
        source=PolicySource(args.policies, under=args.profile,
                            allow_other_profile=args.any_profile),
        progress=not args.quiet,
    )
    print(format_table(report))
    if args.json:
        write_json(args.json, report.to_json())
    if replay_dir is not None:
        from usv_mujoco.experiments.runs.replays import replay_to_html

        for method in args.methods:
            for i in range(args.replays):
                path = replay_dir / f"{args.task}_{method}_episode{i}.html"
                replay_to_html(method, args.task, evaluation_seed(args.seed, i), path,
                               args.policies, args.profile, args.any_profile)
                print(f"replay: {path}")
    return 0


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """Evaluations are short and deterministic: they are rerun, not resumed."""
    return "evaluations are not resumed: rerun the command to evaluate again"
