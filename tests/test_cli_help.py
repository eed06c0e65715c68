"""``usv-mujoco [COMMAND] --help``: a description, an example and help on every option, as
plain text (issue 30's CLI help)."""

from __future__ import annotations

import argparse
import re

import pytest

from usv_mujoco import cli

COMMANDS = [module.__name__.rsplit(".", 1)[1] for module in cli.SUBCOMMANDS]
MARKUP = re.compile(r"``|:[a-z]+:`|`[^`\s]+`_")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _help(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exit_:
        cli.main([*argv, "--help"])
    assert exit_.value.code == 0
    return capsys.readouterr().out


def test_the_top_level_help_is_plain_text_with_an_example(capsys):
    text = _help(capsys, [])
    assert not MARKUP.search(text), MARKUP.search(text)
    assert "example:\n  usv-mujoco " in text
    for command in COMMANDS:
        assert command in text


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_has_a_description_an_example_and_help_on_every_option(capsys,
                                                                                 command):
    parser = _subparsers(cli.build_parser())[command]
    assert parser.description and len(parser.description) > 80
    assert parser.epilog.startswith("example:\n  usv-mujoco ")
    for action in parser._actions:
        assert action.help, f"{command} {action.option_strings} has no help"
    text = _help(capsys, [command])
    assert not MARKUP.search(text), MARKUP.search(text)
    assert f"usv-mujoco {command} " in text.split("example:")[1]


@pytest.mark.parametrize(("command", "flag", "default"), [
    ("evaluate", "--episodes", "1000"), ("evaluate", "--seed", "0"),
    ("train", "--checkpoint-every", "25"), ("sweep", "--episodes", "200"),
    ("reproduce", "--replays", "1"), ("replay", "--task", "path_planning"),
])
def test_defaults_are_shown(capsys, command, flag, default):
    lines = _help(capsys, [command]).split("options:")[1].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"  {flag} "))
    end = next(i for i in range(start + 1, len(lines)) if not lines[i].startswith("     "))
    assert f"(default: {default})" in " ".join(" ".join(lines[start:end]).split())
