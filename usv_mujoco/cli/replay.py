"""``usv-mujoco replay``: write a self-contained HTML replay (meshcat)."""

from __future__ import annotations

import argparse

from usv_mujoco.cli.common import SEED, check_args
from usv_mujoco.experiments.methods.registry import METHODS


def add_parser(commands) -> None:
    replay = commands.add_parser("replay", help="write a self-contained HTML replay (meshcat)")
    replay.add_argument("--method", choices=list(METHODS),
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
    replay.set_defaults(run=run, interrupted=lambda args, exc: "rerun it to write the replay")


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.runs.replays import play_and_record
    from usv_mujoco.experiments.runs.rollout import evaluation_seed
    from usv_mujoco.io import check_target
    from usv_mujoco.render import html_from_npz, write_html

    check_args(args, seed=SEED, episode=(0, None))
    for target in (args.out, args.save_npz):  # both, before anything is written
        if target:
            check_target(target)
    if args.from_npz:
        path = html_from_npz(args.from_npz, args.out)
        print(f"replay: {path}")
        return 0
    if not args.method:
        raise ValueError("give --method (or --from a saved .npz recording)")
    recording = play_and_record(args.method, args.task, evaluation_seed(args.seed, args.episode),
                                args.policies)
    write_html(recording, args.out)
    if args.save_npz:
        recording.save_npz(args.save_npz)
    outcome = "success" if recording.flags.get("success") else "no success"
    print(f"replay: {args.out} ({recording.steps} steps, {outcome})")
    return 0
