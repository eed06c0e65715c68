"""``usv-mujoco evaluate``: run methods on the same seeded episodes."""

from __future__ import annotations

import argparse

from usv_mujoco.cli.common import (
    EPISODES,
    SEED,
    WORKERS,
    add_profile_options,
    check_args,
    check_policies,
    chosen_profile,
    comma_list,
    example,
    note_other_levers,
    per_seed,
    policy_sources,
)
from usv_mujoco.experiments.methods.loaders import LAYOUTS
from usv_mujoco.experiments.methods.registry import METHODS, PAPER_METHODS
from usv_mujoco.experiments.runs.backends import default_workers

DESCRIPTION = """\
Run methods on the same seeded episodes of a task and print their success, goal, collision,
path length and clearance rates (with the paper's figures beside them on path_planning).

Episode i of an evaluation seeded s meets the same scene for every method and every run, so two
evaluations with the same --seed compare method against method. A group of seeds trained
together (train --seeds) is evaluated seed by seed."""


def add_parser(commands) -> None:
    evaluate = commands.add_parser(
        "evaluate", help="run methods on the same seeded episodes", description=DESCRIPTION,
        epilog=example("usv-mujoco evaluate --episodes 100 --json eval.json",
                       "usv-mujoco evaluate --methods per_ddqn --policies runs/per_ddqn"))
    evaluate.add_argument("--methods", type=comma_list, default=list(PAPER_METHODS),
                          metavar="M1,M2,...",
                          help=f"comma-separated, from {', '.join(METHODS)} (default: the "
                               f"paper's, {','.join(PAPER_METHODS)})")
    evaluate.add_argument("--episodes", type=int, default=1000,
                          help=f"evaluation episodes per method, 1 to {EPISODES[1]}")
    evaluate.add_argument("--seed", type=int, default=0,
                          help=f"evaluation seed, 0 to {SEED[1]}: it draws the scenes")
    evaluate.add_argument("--task", default="path_planning", help="any usv suite task")
    evaluate.add_argument("--json", default=None, metavar="FILE",
                          help="also write the report to this JSON file (a group: one file "
                               "per seed, FILE's name with .seed-<s>)")
    evaluate.add_argument("--policies", default=None, metavar="DIR",
                          help=f"the saved policies (default: the profile's shipped ones): "
                               f"{LAYOUTS}")
    evaluate.add_argument("--workers", type=int, default=default_workers(),
                          help="worker processes (default: all cores)")
    evaluate.add_argument("--replays", type=int, default=0, metavar="K",
                          help="also write HTML replays of the first K episodes per method")
    evaluate.add_argument("--replay-dir", default="replays", metavar="DIR",
                          help="where replays go")
    add_profile_options(evaluate, "the scenes follow")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(run=run, interrupted=interrupted)


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.runs.evaluation import PolicySource, evaluate, format_table
    from usv_mujoco.io import check_target, make_dir, write_json

    check_args(args, seed=SEED, episodes=EPISODES, workers=WORKERS,
               replays=(0, args.episodes))
    profile = chosen_profile(args)
    sources = policy_sources(args.policies)
    if args.json:
        for seed, _ in sources:
            check_target(per_seed(args.json, seed))  # fail before the evaluation, not after it
    if len(sources) > 1 or args.any_profile:  # every policy loads before any is evaluated
        check_policies(args.methods, sources, profile, args.any_profile)
    if args.any_profile:
        note_other_levers("evaluate", args.methods, sources, profile)
    replay_dir = make_dir(args.replay_dir) if args.replays else None
    for seed, policies in sources:
        if seed is not None:
            print(f"policies {policies} (training seed {seed}):")
        report, _ = evaluate(
            args.methods, episodes=args.episodes, seed=args.seed, task=args.task,
            workers=args.workers,
            source=PolicySource(policies, under=profile, allow_other_profile=args.any_profile),
            progress=not args.quiet,
        )
        print(format_table(report))
        if args.json:
            write_json(per_seed(args.json, seed), report.to_json())
        if replay_dir is not None:
            _replays(args, replay_dir, policies, profile, seed)
    return 0


def _replays(args: argparse.Namespace, replay_dir, policies: str | None, profile,
             seed: int | None) -> None:
    """The HTML replays of the first ``--replays`` episodes per method."""
    from usv_mujoco.experiments.runs.replays import replay_to_html
    from usv_mujoco.experiments.runs.rollout import evaluation_seed

    for method in args.methods:
        for i in range(args.replays):
            name = per_seed(f"{args.task}_{method}_episode{i}.html", seed)
            path = replay_dir / name
            replay_to_html(method, args.task, evaluation_seed(args.seed, i), path, policies,
                           profile, args.any_profile)
            print(f"replay: {path}")


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """Evaluations are short and deterministic: they are rerun, not resumed."""
    return "evaluations are not resumed: rerun the command to evaluate again"
