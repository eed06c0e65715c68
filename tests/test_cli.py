"""Bad input through every subcommand: one line on stderr, exit 2, nothing written, no work done."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from usv_mujoco import cli
from usv_mujoco.experiments.runs import evaluation
from usv_mujoco.io import locked_directory

LINUX = sys.platform.startswith("linux")  # sysfs refuses new files and folders, even to root


def _one_line_error(capsys, code: int) -> str:
    """The error line of a command that exited with ``code``, checked to be one line."""
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _commands(out) -> dict[str, list[str]]:
    """A quick, valid invocation of each subcommand writing under ``out``."""
    return {
        "train": ["train", "--method", "goal_approaching", "--episodes", "1", "--quiet",
                  "--validation-episodes", "1", "--out", str(out)],
        "evaluate": ["evaluate", "--methods", "random", "--episodes", "1", "--workers", "1",
                     "--quiet"],
        "sweep": ["sweep", "--axis", "mass=1x", "--methods", "random", "--episodes", "1",
                  "--workers", "1", "--quiet", "--out", str(out)],
        "reproduce": ["reproduce", "--episodes", "1", "--workers", "1", "--quiet", "--out",
                      str(out)],
        "replay": ["replay", "--method", "random", "--out", str(out / "r.html")],
    }


@pytest.mark.parametrize("command", ["train", "evaluate", "sweep", "reproduce", "replay"])
@pytest.mark.parametrize("seed", ["-1", str(2**32), str(2**70)])
def test_seeds_out_of_range_name_the_flag_and_its_range(tmp_path, capsys, command, seed):
    out = tmp_path / "out"
    err = _one_line_error(capsys, cli.main([*_commands(out)[command], "--seed", seed]))
    assert err == (f"usv-mujoco {command}: error: --seed must be from 0 to 4294967295 "
                   f"(2**32 - 1), got {seed}\n")
    assert not out.exists()  # no empty output folder left behind


@pytest.mark.parametrize(
    ("command", "flag", "value", "bound"),
    [
        ("train", "--checkpoint-every", "-5", "from 0 to 1000000"),
        ("train", "--episodes", "0", "from 1 to 1000000"),
        ("train", "--validation-episodes", "0", "from 1 to 1000000"),
        ("evaluate", "--replays", "-1", "from 0 to 1"),
        ("evaluate", "--workers", "0", "from 1 to 1024"),
        ("reproduce", "--replays", "-1", "from 0 to 1"),
        ("reproduce", "--variant-episodes", "0", "from 1 to 1000000"),
        ("reproduce", "--train-episodes", "0", "from 1 to 1000000"),
        ("sweep", "--retrain-episodes", "0", "from 1 to 1000000"),
        ("replay", "--episode", "-1", "from 0 to 999999"),
    ],
)
def test_counts_out_of_range_name_the_flag(tmp_path, capsys, command, flag, value, bound):
    out = tmp_path / "out"
    err = _one_line_error(capsys, cli.main([*_commands(out)[command], flag, value]))
    assert err == f"usv-mujoco {command}: error: {flag} must be {bound}, got {value}\n"
    assert not out.exists()


def test_sweep_refuses_repeated_methods(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [*_commands(out)["sweep"], "--methods", "random,random"]
    err = _one_line_error(capsys, cli.main(argv))
    assert "methods must be distinct" in err and not out.exists()


def test_output_paths_that_are_files_are_one_line(tmp_path, capsys):
    file = tmp_path / "file"
    file.write_text("x")
    cases = [
        ([*_commands(file / "sub")["train"]], "is not a directory"),
        ([*_commands(file)["sweep"]], f"cannot use {file} as a directory: it is a file"),
        ([*_commands(file)["reproduce"]], f"cannot use {file} as a directory: it is a file"),
        ([*_commands(tmp_path)["evaluate"], "--methods", "per_ddqn", "--policies", str(file)],
         f"policies directory {file} is not a directory"),
    ]
    for argv, message in cases:
        assert message in _one_line_error(capsys, cli.main(argv))
    assert file.read_text() == "x"


@pytest.mark.skipif(not LINUX, reason="needs a place even root cannot write (sysfs)")
@pytest.mark.parametrize("command", ["train", "sweep", "reproduce"])
def test_unwritable_out_is_one_line(capsys, command):
    out = Path("/sys/usv-mujoco-test")
    err = _one_line_error(capsys, cli.main(_commands(out)[command]))
    assert f"cannot create directory {out}" in err


@pytest.mark.skipif(not LINUX, reason="needs a place even root cannot write (sysfs)")
def test_unwritable_outputs_of_evaluate_fail_before_the_evaluation(capsys, monkeypatch):
    def no_evaluation(*args, **kwargs):
        raise AssertionError("evaluated although the output cannot be written")

    monkeypatch.setattr(evaluation, "evaluate", no_evaluation)
    base = _commands(Path("unused"))["evaluate"]
    for extra, message in [(["--json", "/sys/usv.json"], "cannot write /sys/usv.json"),
                           (["--replays", "1", "--replay-dir", "/sys/usv-replays"],
                            "cannot create directory /sys/usv-replays")]:
        assert message in _one_line_error(capsys, cli.main([*base, *extra]))


def test_replay_checks_both_outputs_before_writing_either(tmp_path, capsys):
    html, npz = tmp_path / "r.html", tmp_path / "missing" / "r.npz"
    argv = ["replay", "--method", "random", "--out", str(html), "--save-npz", str(npz)]
    assert "directory" in _one_line_error(capsys, cli.main(argv))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["sweep", "reproduce"])
def test_a_second_writer_of_sweep_or_reproduce_is_refused(tmp_path, capsys, command):
    out = tmp_path / "out"
    with locked_directory(out):  # a first run, still going
        err = _one_line_error(capsys, cli.main(_commands(out)[command]))
    assert f"{out} is in use by another run (pid {os.getpid()}: " in err
    assert sorted(p.name for p in out.iterdir()) == []


def test_any_other_os_error_is_one_line(tmp_path, capsys, monkeypatch):
    from usv_mujoco.experiments.runs import training

    def unreadable(*args, **kwargs):
        raise PermissionError(13, "Permission denied", "/somewhere/policies")

    monkeypatch.setattr(training, "train_method", unreadable)
    err = _one_line_error(capsys, cli.main(_commands(tmp_path / "out")["train"]))
    assert err == "usv-mujoco train: error: Permission denied: /somewhere/policies\n"


def test_outputs_that_are_pipes_or_devices_are_refused_and_kept(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(evaluation, "evaluate", lambda *a, **k: pytest.fail("evaluated"))
    os.mkfifo(tmp_path / "pipe")
    targets = [tmp_path / "pipe"]
    if os.geteuid() == 0:  # a full device, as /dev/full
        os.mknod(tmp_path / "full", 0o600 | stat.S_IFCHR, os.makedev(1, 7))
        targets.append(tmp_path / "full")
    html = str(tmp_path / "r.html")
    for target in map(str, targets):
        for argv in (["replay", "--method", "random", "--out", target],
                     ["replay", "--method", "random", "--out", html, "--save-npz", target],
                     [*_commands(tmp_path)["evaluate"], "--json", target]):
            err = _one_line_error(capsys, cli.main(argv))
            assert f"cannot write {target}: it is a " in err and "not a regular file" in err
        assert not stat.S_ISREG(os.lstat(target).st_mode)
    assert sorted(os.listdir(tmp_path)) == sorted(p.name for p in targets)


@pytest.mark.parametrize("module", ["usv_mujoco", "usv_mujoco.cli"])
def test_python_dash_m_runs_the_command(module, tmp_path):
    run = [sys.executable, "-m", module]
    helped = subprocess.run([*run, "--help"], capture_output=True, text=True, timeout=120)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: usv-mujoco ")
    assert "reproduce" in helped.stdout
    refused = subprocess.run([*run, "evaluate", "--methods", "random", "--episodes", "0"],
                             capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert refused.returncode == 2 and refused.stderr.startswith("usv-mujoco evaluate: error:")
    assert refused.stderr.count("\n") == 1
