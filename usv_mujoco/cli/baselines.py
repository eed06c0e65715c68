"""``usv-mujoco baselines``: SB3's PPO, A2C and DQN and CleanRL's DQN on the training tasks,
over seeds: run the job, reproduce one cell, write the tables and figures."""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path

from usv_mujoco.cli.common import EPISODES, WORKERS, check_args, example, seed_list
from usv_mujoco.experiments.baselines.plan import ALGORITHMS, TASKS, Plan, shipped_records
from usv_mujoco.experiments.runs.backends import BACKENDS

RECORDS = "assets/baselines"
DESCRIPTION = """\
Reference scores of the learners RL users bring: Stable-Baselines3's PPO, A2C and DQN and
CleanRL's DQN on the Scaled ids of the three training tasks, over seeds, on the batch.

'run' searches each learner's learning rate on the main scene's validation scenes, then trains
every cell (learner x task x seed) and evaluates it on the paper's 1000 evaluation scenes
(the main scene's also on its current and noisy variants); each cell is a piece, recorded as it
ends: rerun the same command to continue. 'cell' retrains one shipped cell and checks that it
equals its record to the bit. 'tables' writes the tables and learning curves of the records.
Needs the sb3 extra: pip install usv-mujoco[sb3]."""
RUN = """\
The search (each learner's learning rate times 0.3, 1 and 3 on the main scene's validation
scenes, the same budget for each), then every cell: train, validate at evenly spaced steps (the
learning curve), evaluate the final and the best-validated policy. Each finished piece is a
record in --out; a rerun reuses it."""
CELL = """\
Retrain one shipped cell (learner, task, seed) with its record's settings and check that the
parameters, the learning curve and the evaluation equal the record to the bit; exit status 1
naming what differs."""
TABLES = """\
One table per training task (success % over seeds with its 95% t interval, path, steps, wall
time) in DIR/tables.md and the learning curves (mean and min to max over seeds) as PNGs."""


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "baselines", help="SB3 and CleanRL learners on every task, over seeds",
        description=DESCRIPTION, epilog=example(
            f"usv-mujoco baselines run --out {RECORDS}",
            "usv-mujoco baselines cell --task path_planning --algorithm ppo --seed 0",
            "usv-mujoco baselines tables --out report/baselines"))
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION",
                                    help="run, cell or tables")
    run_parser = actions.add_parser(
        "run", help="the search and every cell (resumable)", description=RUN,
        epilog=example(f"usv-mujoco baselines run --out {RECORDS}",
                       "usv-mujoco baselines run --out /tmp/b --steps 2000 --seeds 0 "
                       "--episodes 20 --no-search"))
    run_parser.add_argument("--out", default=RECORDS, metavar="DIR",
                            help="where the records go (reused on rerun)")
    run_parser.add_argument("--steps", type=int, default=None,
                            help="environment steps of every run, the search's too (default: "
                                 f"the plan's, {dict(Plan().budgets)}; the search's "
                                 f"{Plan().search_steps})")
    run_parser.add_argument("--seeds", type=seed_list, default=None,
                            help=f"training seeds (default {','.join(map(str, Plan().seeds))})")
    run_parser.add_argument("--checkpoints", type=int, default=Plan.checkpoints,
                            help="validation checks per run (the learning curve's points)")
    run_parser.add_argument("--validation-episodes", type=int,
                            default=Plan.validation_episodes, help="episodes per check")
    run_parser.add_argument("--episodes", type=int, default=Plan.evaluation_episodes,
                            help="evaluation episodes per variant")
    run_parser.add_argument("--no-search", action="store_true",
                            help="skip the search: the base settings serve (a quick check)")
    run_parser.add_argument("--backend", choices=BACKENDS, default="local",
                            help="where the pieces run")
    run_parser.add_argument("--ray-address", default=None,
                            help="with --backend ray: the cluster (default: a local Ray)")
    run_parser.add_argument("--workers", type=int, default=1,
                            help="pieces at once (each trains on one core)")
    run_parser.set_defaults(run=run, interrupted=interrupted)

    cell = actions.add_parser(
        "cell", help="retrain one shipped cell, check it to the bit", description=CELL,
        epilog=example("usv-mujoco baselines cell --task path_planning --algorithm ppo "
                       "--seed 0"))
    cell.add_argument("--task", choices=TASKS, required=True, help="the training task")
    cell.add_argument("--algorithm", choices=ALGORITHMS, required=True, help="the learner")
    cell.add_argument("--seed", type=int, required=True, help="the training seed")
    cell.add_argument("--records", default=None, metavar="DIR",
                      help="the records (default: the shipped ones, the package's assets)")
    cell.add_argument("--json", default=None, metavar="FILE",
                      help="also write the reproduced record here")
    cell.set_defaults(run=run_cell, interrupted=lambda args, exc: "nothing is kept")

    tables = actions.add_parser(
        "tables", help="the tables and figures of the records", description=TABLES,
        epilog=example("usv-mujoco baselines tables --out report/b"))
    tables.add_argument("--records", default=None, metavar="DIR",
                        help="the records (default: the shipped ones, the package's assets)")
    tables.add_argument("--out", required=True, metavar="DIR",
                        help="where tables.md and the learning curves go")
    tables.set_defaults(run=run_tables, interrupted=lambda args, exc: "nothing is kept")


def run(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.baselines import job

    check_args(args, checkpoints=(2, None), validation_episodes=EPISODES, episodes=EPISODES,
               workers=WORKERS)
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    base = Plan()
    plan = Plan(budgets=base.budgets if args.steps is None else dict.fromkeys(TASKS, args.steps),
                search_steps=base.search_steps if args.steps is None else args.steps,
                seeds=tuple(args.seeds or base.seeds), checkpoints=args.checkpoints,
                validation_episodes=args.validation_episodes,
                evaluation_episodes=args.episodes, search=not args.no_search)
    done = job.run(args.out, plan, args.backend, args.workers, args.ray_address)
    for algorithm, choice in done["chosen"].items():
        print(f"{algorithm}: {choice['candidate']} {choice['hyperparameters']}")
    print(f"records: {len(done['records'])} cells in {args.out}")
    return 0


def run_cell(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.baselines import job
    from usv_mujoco.io import dumps, read_json, write_json

    records = shipped_records() if args.records is None else Path(args.records)
    path = records / f"{job.cell_name(args.task, args.algorithm, args.seed)}.json"
    if not path.exists():
        raise FileNotFoundError(f"no shipped record {path} (seeds: see {records})")
    record = read_json(path)
    again = json.loads(dumps(job.run_piece(job.job_of(record))))
    if args.json:
        write_json(args.json, again)
    changed = job.differences(record, again)
    print(f"{path.name}: train {again['wall_s']['train']:.0f} s; success "
          + ", ".join(f"{task} {100 * m['success_rate']:.1f}%"
                      for task, m in again["evaluation"]["metrics"].items()))
    if changed:
        print(f"differs from the record in: {', '.join(changed)}")
        return 1
    print(f"equal to the record to the bit ({', '.join(job.COMPARED)})")
    return 0


def run_tables(args: argparse.Namespace) -> int:
    from usv_mujoco.experiments.baselines import plots, tables

    records = shipped_records() if args.records is None else Path(args.records)
    written = [tables.write(records, args.out), *plots.write(records, args.out)]
    for path in written:
        print(path)
    return 0


def interrupted(args: argparse.Namespace, interrupt: BaseException) -> str:
    """Finished cells are kept as pieces."""
    return (f"finished cells in {args.out} are kept; rerun the same command to continue: "
            f"{shlex.join(['usv-mujoco', *args.argv])}")
