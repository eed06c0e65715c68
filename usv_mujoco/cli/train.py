"""``usv-mujoco train``: train one method with PER-DDQN / dueling DQN, one seed or several
together (``--seeds 0,1,2``: one process, one batch of environments, one batched learner,
a complete run directory per seed in ``DIR/seed-<s>/``)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from usv_mujoco.cli.common import (
    EPISODES,
    SEED,
    add_switch_option,
    check_args,
    example,
    seed_list,
    with_switches,
)
from usv_mujoco.experiments.methods.registry import PROFILES, TRAINABLE

DESCRIPTION = """\
Train one method with PER-DDQN or dueling DQN, from one seed or from several seeds together.

One seed (--seed) writes its run in DIR itself: metrics.csv, checkpoint.pt, a learning curve
and DIR/policy/, the best-validated network. Several seeds (--seeds) train in one process, one
batch of environments, and write a complete run per seed in DIR/seed-<s>/. A run interrupted
by Ctrl-C or SIGTERM checkpoints first; --resume continues it with the same options."""


def add_parser(commands) -> None:
    train = commands.add_parser(
        "train", help="train one method with PER-DDQN / dueling DQN", description=DESCRIPTION,
        epilog=example("usv-mujoco train --method per_ddqn --seed 0 --out runs/per_ddqn",
                       "usv-mujoco train --method per_ddqn --seeds 0,1,2 --out runs/group",
                       "usv-mujoco evaluate --methods per_ddqn --policies runs/per_ddqn"))
    train.add_argument("--method", required=True, choices=sorted(TRAINABLE),
                       help="the method to train")
    train.add_argument("--episodes", type=int, default=None,
                       help="training episodes (default: the paper's budget for the method)")
    seeds = train.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=None,
                       help=f"0 to {SEED[1]} (default: 0); the run lives in DIR itself")
    seeds.add_argument("--seeds", type=seed_list, default=None, metavar="S1,S2,...",
                       help="comma-separated distinct seeds trained together, each in "
                            "DIR/seed-<s>")
    train.add_argument("--out", required=True, metavar="DIR",
                       help="run directory (metrics, checkpoint, policy)")
    train.add_argument("--resume", action="store_true",
                       help="continue from DIR's checkpoint.pt (a group: each seed's; a seed "
                            "without one starts from scratch, and says so)")
    train.add_argument("--policies", default=None, metavar="DIR",
                       help="directory of trained sub-agents for the ensemble, one folder per "
                            "method (default: the profile's shipped policies); with --seeds, "
                            "seed s reads DIR/seed-<s>/ where every seed has one")
    train.add_argument("--checkpoint-every", type=int, default=25, metavar="N",
                       help="checkpoint every N episodes (0: only at the end and when "
                            "interrupted)")
    train.add_argument("--validation-episodes", type=int, default=None, metavar="N",
                       help="greedy episodes per validation check (default: 100); a resumed "
                            "run keeps the count it started with")
    train.add_argument("--profile", choices=list(PROFILES), default="default",
                       help="the readings of the paper to train under")
    add_switch_option(train)
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=run, interrupted=interrupted)


def _runs(args: argparse.Namespace):
    """The seed runs the arguments ask for (`SeedRun`s)."""
    from usv_mujoco.experiments.runs.training import SeedRun

    policies = Path(args.policies) if args.policies else None
    if args.seeds is None:
        return [SeedRun(0 if args.seed is None else args.seed, Path(args.out), policies)]
    per_seed = policies is not None and all((policies / f"seed-{s}").is_dir() for s in args.seeds)
    return [SeedRun(s, Path(args.out) / f"seed-{s}",
                    policies / f"seed-{s}" if per_seed else policies) for s in args.seeds]


SINGLE_RUN_FILES = ("checkpoint.pt", "metrics.csv", "policy")
"""What a one-seed run keeps in its DIR (a group keeps them in DIR/seed-<s>/)."""


def _check_layout(args: argparse.Namespace) -> None:
    """Refuse a one-seed run into a group's DIR, or a group into a one-seed run's."""
    out = Path(args.out)
    if not out.is_dir():
        return
    if args.seeds is None:
        groups = sorted(p.name for p in out.glob("seed-*") if p.is_dir())
        if groups:
            raise ValueError(f"{out} holds a group of seeds ({', '.join(groups)}, from "
                             f"--seeds): give --seeds to continue it, or another --out")
        return
    single = [name for name in SINGLE_RUN_FILES if (out / name).exists()]
    if single:
        raise ValueError(f"{out} holds a one-seed run ({', '.join(single)}, from --seed): "
                         f"give --seed to continue it, or another --out")


def _check_resume(args: argparse.Namespace, runs, validation_episodes: int) -> None:
    """Refuse a resume whose validation count differs from the one its run validated with;
    say which seeds have no checkpoint to resume from (they start from scratch)."""
    from usv_mujoco.io import read_json

    for seed_run in runs:
        manifest = seed_run.out_dir / "policy" / "manifest.json"
        if manifest.is_file():
            recorded = read_json(manifest).get("validation_episodes")
            if recorded is not None and recorded != validation_episodes:
                raise ValueError(
                    f"--validation-episodes {validation_episodes} differs from the {recorded} "
                    f"the run in {seed_run.out_dir} validated with (its scores and best policy "
                    f"would mix both): resume with --validation-episodes {recorded}")
    for seed_run in runs:
        if not (seed_run.out_dir / "checkpoint.pt").exists():
            print(f"usv-mujoco train: {seed_run.out_dir}/checkpoint.pt does not exist: seed "
                  f"{seed_run.seed} starts from scratch", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.runs.training import (
        VALIDATION_EPISODES,
        TrainingSetup,
        train_method,
    )
    from usv_mujoco.io import check_free

    check_args(args, seed=SEED, episodes=EPISODES, checkpoint_every=(0, EPISODES[1]),
               validation_episodes=EPISODES)
    _check_layout(args)
    runs = _runs(args)
    for seed_run in runs:
        checkpoint = seed_run.out_dir / "checkpoint.pt"
        if checkpoint.exists() and not args.resume:
            raise FileExistsError(f"{checkpoint} exists: pass --resume to continue that run, or "
                                  "use another --out")
        check_free(seed_run.out_dir)  # every seed's, before any directory is made
    validation = args.validation_episodes or VALIDATION_EPISODES
    if args.resume:
        _check_resume(args, runs, validation)
    manifests = train_method(args.method, runs, TrainingSetup(
        episodes=args.episodes, resume=args.resume, progress=not args.quiet,
        checkpoint_every=args.checkpoint_every, validation_episodes=args.validation_episodes,
        command=shlex.join(["usv-mujoco", *args.argv]),
        profile=with_switches(PROFILES[args.profile], args.switch),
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
