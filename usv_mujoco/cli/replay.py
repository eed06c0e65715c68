"""``usv-mujoco replay``: write a self-contained HTML replay (meshcat)."""

from __future__ import annotations

import argparse

from usv_mujoco.cli.common import (
    EPISODES,
    SEED,
    add_profile_options,
    check_args,
    check_policies,
    chosen_profile,
    example,
    note_other_levers,
    per_seed,
    policy_sources,
)
from usv_mujoco.experiments.methods.loaders import LAYOUTS
from usv_mujoco.experiments.methods.registry import METHODS

DESCRIPTION = """\
Play one episode of a method and write it as a self-contained HTML page (meshcat): the vessel,
the obstacles, the goal, the trajectory, and the sub-agent in control when the method chooses
between sub-agents. Open it in any browser, offline.

With --seed and --episode it plays the scene that episode of 'usv-mujoco evaluate --seed'
met. --from renders a recording saved earlier with --save-npz instead of playing one. A group
of seeds trained together (train --seeds) writes one page per seed."""


def add_parser(commands) -> None:
    replay = commands.add_parser(
        "replay", help="write a self-contained HTML replay (meshcat)", description=DESCRIPTION,
        epilog=example("usv-mujoco replay --method ensemble --episode 3 --out ensemble.html",
                       "usv-mujoco replay --method per_ddqn --policies runs/per_ddqn "
                       "--out run.html"))
    replay.add_argument("--method", choices=list(METHODS),
                        help="who drives; 'random' needs no policies")
    replay.add_argument("--task", default="path_planning",
                        help="the usv suite task to play; the method must fit it")
    replay.add_argument("--seed", type=int, default=0,
                        help=f"evaluation seed, 0 to {SEED[1]}: with --episode, the scene "
                             f"evaluate used")
    replay.add_argument("--episode", type=int, default=0,
                        help=f"which evaluation episode's scene to play, 0 to "
                             f"{EPISODES[1] - 1}")
    replay.add_argument("--out", required=True, metavar="FILE",
                        help="HTML file to write (a group: one per seed, FILE's name with "
                             ".seed-<s>)")
    replay.add_argument("--policies", default=None, metavar="DIR",
                        help=f"the saved policies (default: the profile's shipped ones): {LAYOUTS}")
    add_profile_options(replay, "the scene follows")
    replay.add_argument("--save-npz", default=None, metavar="FILE",
                        help="also save the recording here (.npz)")
    replay.add_argument("--from", dest="from_npz", default=None, metavar="FILE",
                        help="render a saved .npz recording instead of playing an episode")
    replay.set_defaults(run=run, interrupted=lambda args, exc: "rerun it to write the replay")


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.runs.evaluation import check_fits, check_task
    from usv_mujoco.experiments.runs.replays import play_and_record
    from usv_mujoco.experiments.runs.rollout import evaluation_seed
    from usv_mujoco.io import check_target
    from usv_mujoco.render import html_from_npz, write_html

    check_args(args, seed=SEED, episode=(0, EPISODES[1] - 1))
    if args.from_npz:
        if args.save_npz:
            raise ValueError("--save-npz saves a played episode: drop it with --from")
        check_target(args.out)
        path = html_from_npz(args.from_npz, args.out)
        print(f"replay: {path}")
        return 0
    if not args.method:
        raise ValueError("give --method (or --from a saved .npz recording)")
    profile = chosen_profile(args)
    check_fits([args.method], check_task(args.task), profile)
    sources = policy_sources(args.policies)
    for seed, _ in sources:  # every output, before anything is written
        for target in (args.out, args.save_npz):
            if target:
                check_target(per_seed(target, seed))
    check_policies([args.method], sources, profile, args.any_profile)
    if args.any_profile:
        note_other_levers("replay", [args.method], sources, profile)
    for seed, policies in sources:
        recording = play_and_record(args.method, args.task,
                                    evaluation_seed(args.seed, args.episode), policies,
                                    profile, args.any_profile)
        out = per_seed(args.out, seed)
        write_html(recording, out)
        if args.save_npz:
            recording.save_npz(per_seed(args.save_npz, seed))
        outcome = "success" if recording.flags.get("success") else "no success"
        print(f"replay: {out} ({recording.steps} steps, {outcome})")
    return 0
