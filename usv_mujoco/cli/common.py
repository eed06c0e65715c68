"""What every subcommand shares: argument types and checks, and interrupts (SIGINT, SIGTERM)
raised as `Interrupted` so that work in progress is saved."""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from usv_mujoco.suite.batch import MAX_ENVS, SEED_MAX, is_seed

SEED = (0, SEED_MAX)
"""The range of every ``--seed``."""
EPISODES_MAX = 10**6
"""The most episodes any count flag asks for (a thousand times the paper's evaluation): a
larger count would not finish, and its per-episode records would not fit in memory."""
EPISODES = (1, EPISODES_MAX)
"""The range of every episode count."""
WORKERS = (1, 1024)
"""The range of every ``--workers``."""
SEEDS_MAX = MAX_ENVS
"""The most seeds trained together: one batch holds one environment per seed."""


class HelpFormatter(argparse.RawDescriptionHelpFormatter,
                    argparse.ArgumentDefaultsHelpFormatter):
    """Descriptions and examples as written (line breaks kept), and each option's default after
    its help where the help does not already say it (a default of None, False or an empty list
    is not shown: there the help says what leaving the option out means)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (default is None or default is False or default == [] or default == argparse.SUPPRESS
                or "default" in text):
            return text
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (exit status 2), like every other
    refusal of the command (``--help`` gives the usage), with `HelpFormatter` help."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def example(*commands: str) -> str:
    """A subcommand's epilog: its example command lines."""
    return "example:\n" + "\n".join(f"  {command}" for command in commands)


def comma_list(text: str) -> list[str]:
    """A comma-separated list of names (at least one, none empty)."""
    names = [name.strip() for name in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"give comma-separated names with none empty, "
                                         f"got {text!r}")
    return names


def seed_list(text: str) -> list[int]:
    """Comma-separated distinct seeds (at least one, none empty), each 0 to 2**32 - 1, at most
    `SEEDS_MAX` of them."""
    items = [item.strip() for item in text.split(",")]
    accepted = (f"give comma-separated distinct integers from 0 to {SEED_MAX}, at most "
                f"{SEEDS_MAX} of them, got {text!r}")
    try:
        seeds = [int(item) for item in items]
    except ValueError:
        empty = next((i for i, item in enumerate(items) if not item), None)
        where = "" if empty is None else f" (item {empty + 1} is empty)"
        raise argparse.ArgumentTypeError(f"{accepted}{where}") from None
    if len(set(seeds)) != len(seeds) or len(seeds) > SEEDS_MAX or not all(map(is_seed, seeds)):
        raise argparse.ArgumentTypeError(accepted)
    return seeds


def check_args(args: argparse.Namespace, **ranges: tuple[int, int | None]) -> None:
    """Raise ValueError naming the flag of the first ``name=(low, high)`` argument out of range.

    Arguments left at None (their default) are not checked; ``high`` None means no upper bound.
    """
    for name, (low, high) in ranges.items():
        value = getattr(args, name)
        if value is None or low <= value and (high is None or value <= high):
            continue
        flag = "--" + name.replace("_", "-")
        if high == SEED_MAX:
            raise ValueError(f"{flag} must be from 0 to {SEED_MAX} (2**32 - 1), got {value}")
        bound = f">= {low}" if high is None else f"from {low} to {high}"
        raise ValueError(f"{flag} must be {bound}, got {value}")


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signal_of(exc: BaseException | None) -> int:
    """The signal behind an interrupt: the `Interrupted` in its chain, else SIGINT."""
    while exc is not None:
        if isinstance(exc, Interrupted):
            return exc.signum
        exc = exc.__cause__ or exc.__context__
    return signal.SIGINT


@contextlib.contextmanager
def interrupts_raise() -> Iterator[None]:
    """While the block runs, SIGINT and SIGTERM raise `Interrupted` in the main thread.

    SIGTERM (what ``kill``, batch schedulers and service managers send) then takes the same
    path as Ctrl-C: a training run checkpoints before it stops. The previous handlers come back
    afterwards. Outside the main thread (where Python delivers no signals) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


def add_profile_options(parser: argparse.ArgumentParser, what: str) -> None:
    """``--profile``, ``--lever`` and ``--any-profile``: what a command's policies must have
    been trained under (``what``: what the profile also sets, for the help)."""
    from usv_mujoco.experiments.methods.registry import LEVER_VALUES, PROFILES

    levers = "; ".join(f"{name}: {', '.join(map(str, values))}"
                       for name, values in LEVER_VALUES.items())
    parser.add_argument("--profile", choices=list(PROFILES), default="default",
                        help=f"the readings of the paper {what} and the policies were trained "
                             f"under")
    parser.add_argument("--lever", action="append", default=[], metavar="NAME=VALUE",
                        help=f"a lever of the ensemble moved from its default, repeatable, as "
                             f"the policies were trained with (reproduce --levers); values: "
                             f"{levers}")
    add_switch_option(parser)
    parser.add_argument("--any-profile", action="store_true",
                        help="load policies trained under another profile or other levers "
                             "(a deliberate cross-profile study); they act with this command's "
                             "levers, and a line on stderr says where those differ")


def add_switch_option(parser: argparse.ArgumentParser) -> None:
    """``--switch NAME=VALUE``: a switch set against the profile's value."""
    from usv_mujoco.experiments.methods.registry import SWITCH_VALUES

    values = "; ".join(f"{name}: {', '.join(map(str, v))}" for name, v in SWITCH_VALUES.items())
    parser.add_argument("--switch", action="append", default=[], metavar="NAME=VALUE",
                        help=f"a switch set against the profile's value, repeatable (e.g. "
                             f"baseline_schedules=main, loss=squared: settings the paper "
                             f"prints that no shipped policy follows); values: {values}")


def with_switches(profile, texts: list[str]):
    """``profile`` with each ``--switch NAME=VALUE`` of ``texts`` set (`registry.Profile`)."""
    from usv_mujoco.experiments.methods.registry import SWITCH_VALUES

    for text in texts:
        name, sep, value = text.partition("=")
        if not sep or name not in SWITCH_VALUES:
            raise ValueError(f"--switch takes NAME=VALUE with NAME one of "
                             f"{list(SWITCH_VALUES)}, got {text!r}")
        by_text = {str(v).lower(): v for v in SWITCH_VALUES[name]}
        if value.strip().lower() not in by_text:
            raise ValueError(f"--switch {name} takes {list(SWITCH_VALUES[name])}, got {value!r}")
        profile = profile.with_switch(name, by_text[value.strip().lower()])
    return profile


def chosen_profile(args: argparse.Namespace):
    """The profile ``--profile`` names with each ``--switch`` set and each ``--lever`` moved
    (`registry.Profile`)."""
    from usv_mujoco.experiments.methods.registry import LEVER_VALUES, PROFILES

    chosen = with_switches(PROFILES[args.profile], args.switch)
    for text in args.lever:
        name, sep, value = text.partition("=")
        if not sep or name not in LEVER_VALUES:
            raise ValueError(f"--lever takes NAME=VALUE with NAME one of {list(LEVER_VALUES)}, "
                             f"got {text!r}")
        try:
            parsed = None if value.strip().lower() == "none" else int(value)
        except ValueError:
            raise ValueError(f"--lever {name} takes {list(LEVER_VALUES[name])}, got "
                             f"{value!r}") from None
        try:
            chosen = chosen.with_switch(name, parsed)
        except ValueError as err:
            raise ValueError(f"--lever {err}") from None
    return chosen


def policy_sources(policies: str | None) -> list[tuple[int | None, str | None]]:
    """(seed, policies) for each set of policies ``--policies`` names: itself (seed None),
    or each seed's run of a group's directory (``train --seeds``)."""
    from usv_mujoco.experiments.methods.loaders import group_runs

    if policies is None:
        return [(None, None)]
    runs = group_runs(Path(policies))
    return [(seed, str(path)) for seed, path in runs.items()] or [(None, policies)]


def per_seed(path: str, seed: int | None) -> str:
    """Output ``path`` for a group's seed ``seed``: ``name.seed-<s>.ext`` (None: ``path``)."""
    if seed is None:
        return path
    target = Path(path)
    return str(target.with_name(f"{target.stem}.seed-{seed}{target.suffix}"))


def check_policies(methods, sources: list[tuple[int | None, str | None]], profile,
                   allow_other_profile: bool = False) -> None:
    """Load every method's policy from every source once: a bad one fails before any work."""
    from usv_mujoco.experiments.methods.registry import load_policy

    for _, policies in sources:
        for method in methods:
            load_policy(method, policies, under=profile, allow_other_profile=allow_other_profile)


def note_other_levers(command: str, methods, sources: list[tuple[int | None, str | None]],
                      profile) -> None:
    """With ``--any-profile``: one line on stderr per loaded policy trained with other levers
    than ``profile``'s, which it then acts with (``--lever`` sets them)."""
    import dataclasses
    import sys

    from usv_mujoco.experiments.methods import loaders, registry
    from usv_mujoco.io import read_json

    wanted = dataclasses.asdict(profile.levers)
    for _, policies in sources:
        root = Path(policies) if policies else loaders.default_policies_dir(profile.name)
        for method in methods:
            if registry.METHODS[method].training is None:
                continue
            folder = loaders.method_dir(root, method)
            record = read_json(folder / "manifest.json").get(loaders.PROFILE, {})
            levers = {**dataclasses.asdict(registry.Levers()), **record.get("levers", {})}
            differ = [f"{k}={levers[k]!r}" for k in wanted if levers[k] != wanted[k]]
            if differ:
                ours = ", ".join(f"{k}={wanted[k]!r}" for k in wanted)
                print(f"usv-mujoco {command}: note: {folder} was trained with "
                      f"{', '.join(differ)}; it acts here with {ours} (--lever sets them)",
                      file=sys.stderr)
