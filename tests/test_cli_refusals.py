"""Refusals of issue 33 (items 2-12): one line on stderr naming the value, exit status 2, and
nothing written or changed before the refusal."""

from __future__ import annotations

import errno
import json
import os

import pytest

from usv_mujoco import cli
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.io import copy_tree, locked_directory

TINY = ["train", "--method", "goal_approaching", "--episodes", "2", "--quiet",
        "--validation-episodes", "1", "--checkpoint-every", "1"]


def _refused(capsys, argv) -> str:
    """The one error line of ``argv``, checked to exit 2 without a traceback."""
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _parser_refused(capsys, argv) -> str:
    """The one error line of an argument the parser refuses (exit status 2)."""
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1, err
    return err


def _full_disk(monkeypatch, name: str = "") -> None:
    """Files opened for writing from a descriptor (the atomic writers' temporary files) whose
    path holds ``name`` fail their writes with ENOSPC, as on a full disk."""
    real_fdopen = os.fdopen

    class Full:
        def __init__(self, file) -> None:
            self._file = file

        def write(self, data) -> int:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __getattr__(self, name):
            return getattr(self._file, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            self._file.close()

    def fdopen(fd, mode="r", *args, **kwargs):
        file = real_fdopen(fd, mode, *args, **kwargs)
        full = "w" in mode and name in os.readlink(f"/proc/self/fd/{fd}")
        return Full(file) if full else file

    monkeypatch.setattr(os, "fdopen", fdopen)


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="finds files by /proc")
def test_a_full_disk_while_checkpointing_names_the_file(tmp_path, capsys, monkeypatch):
    """Item 2: ``torch.save`` turns the write's ENOSPC into a RuntimeError of its own, and the
    OSError names no file; the CLI still says what and where, in one line."""
    _full_disk(monkeypatch, ".checkpoint.pt.")
    out = tmp_path / "run"
    err = _refused(capsys, [*TINY, "--out", str(out)])
    assert err == f"usv-mujoco train: error: No space left on device: {out}/checkpoint.pt\n"
    assert not list(out.rglob("*.tmp"))


def test_a_full_disk_while_writing_json_names_the_file(tmp_path, capsys, monkeypatch):
    _full_disk(monkeypatch)
    target = tmp_path / "eval.json"
    err = _refused(capsys, ["evaluate", "--methods", "random", "--episodes", "1", "--workers",
                            "1", "--quiet", "--json", str(target)])
    assert f"No space left on device: {target}" in err and not target.exists()


def test_replay_of_a_method_on_a_task_it_does_not_fit_is_one_line(tmp_path, capsys):
    """Item 3."""
    out = tmp_path / "r.html"
    err = _refused(capsys, ["replay", "--method", "per_ddqn", "--task", "obstacle_avoidance",
                            "--out", str(out)])
    assert "'per_ddqn' needs observations ['goal_offset']" in err and not out.exists()


@pytest.mark.parametrize(("argv", "flag"), [
    (["evaluate", "--methods", "random", "--episodes", "99999999999999"], "--episodes"),
    (["evaluate", "--methods", "random", "--workers", "99999999"], "--workers"),
    (["evaluate", "--methods", "random", "--episodes", "2", "--replays", "3"], "--replays"),
    (["sweep", "--axis", "mass=1x", "--episodes", "10000000", "--out", "S"], "--episodes"),
    (["reproduce", "--train", "--training-seeds", "70000", "--out", "R"], "--training-seeds"),
    ([*TINY[:3], "--episodes", "10000000", "--out", "T"], "--episodes"),
])
def test_huge_counts_are_refused_with_their_bound(tmp_path, capsys, monkeypatch, argv, flag):
    """Items 4 and 8 (the training seeds' internal name)."""
    monkeypatch.chdir(tmp_path)
    err = _refused(capsys, argv)
    assert f"{flag} must be from " in err and "num_envs" not in err
    assert list(tmp_path.iterdir()) == []


def _moved_lever_policies(tmp_path, lever: dict) -> str:
    """The shipped policies with the ensemble's manifest recording ``lever`` moved."""
    policies = tmp_path / "policies"
    copy_tree(default_policies_dir(), policies)
    manifest = policies / "ensemble" / "manifest.json"
    record = json.loads(manifest.read_text())
    record["profile"]["levers"] = lever
    manifest.write_text(json.dumps(record))
    return str(policies)


def test_replay_and_sweep_advise_options_they_have(tmp_path, capsys):
    """Item 5: replay takes --profile/--lever/--any-profile; sweep names what it evaluates
    under; evaluate's advice for moved levers can be followed."""
    policies = _moved_lever_policies(tmp_path, {"min_control_steps": 3})
    html = tmp_path / "r.html"
    replay = ["replay", "--method", "ensemble", "--policies", policies, "--out", str(html)]
    assert "--lever min_control_steps=3" in _refused(capsys, replay)
    assert cli.main([*replay, "--lever", "min_control_steps=3"]) == 0 and html.exists()
    sweep = ["sweep", "--axis", "mass=1x", "--episodes", "1", "--policies", policies,
             "--out", str(tmp_path / "S")]
    err = _refused(capsys, sweep)
    assert "sweeps evaluate under the default profile" in err and "--any-profile" not in err
    assert not (tmp_path / "S").exists()
    evaluate = ["evaluate", "--methods", "ensemble", "--episodes", "1", "--workers", "1",
                "--quiet", "--policies", policies]
    assert "--lever min_control_steps=3" in _refused(capsys, evaluate)
    assert cli.main([*evaluate, "--lever", "min_control_steps=3"]) == 0
    capsys.readouterr()
    assert cli.main([*evaluate, "--any-profile"]) == 0  # acts with a hold of 1, and says so
    assert "trained with min_control_steps=3; it acts here with min_control_steps=1" in \
        capsys.readouterr().err


def test_resume_with_another_validation_count_is_refused(tmp_path, capsys):
    """Item 6."""
    out = tmp_path / "run"
    assert cli.main([*TINY, "--out", str(out)]) == 0
    before = (out / "metrics.csv").read_bytes()
    capsys.readouterr()
    err = _refused(capsys, [*TINY[:-4], "--validation-episodes", "3", "--checkpoint-every",
                            "1", "--out", str(out), "--resume"])
    assert "--validation-episodes 3 differs from the 1" in err
    assert (out / "metrics.csv").read_bytes() == before


@pytest.mark.parametrize("levers", [{"min_control_steps": -7}, {"bogus": 1}])
def test_a_manifests_levers_are_checked_under_any_profile_too(tmp_path, capsys, levers):
    """Item 7."""
    policies = _moved_lever_policies(tmp_path, levers)
    err = _refused(capsys, ["evaluate", "--methods", "ensemble", "--episodes", "1", "--quiet",
                            "--workers", "1", "--policies", policies, "--any-profile"])
    assert repr(next(iter(levers))) in err or f"{next(iter(levers))}=" in err


@pytest.mark.parametrize("seeds", ["0,,1", "0,1,", ",0", ""])
def test_loose_seed_lists_are_refused(tmp_path, capsys, seeds):
    """Item 8."""
    err = _parser_refused(capsys, [*TINY, "--seeds", seeds, "--out", str(tmp_path / "x")])
    assert "--seeds" in err and repr(seeds) in err
    assert not (tmp_path / "x").exists()


def test_a_group_refused_by_one_seeds_lock_makes_no_directory(tmp_path, capsys):
    """Item 9: the lock of seed 1 refuses the group before seed 0's directory is made."""
    out = tmp_path / "group"
    with locked_directory(out / "seed-1"):
        assert "is in use by another run" in _refused(
            capsys, [*TINY, "--seeds", "0,1", "--out", str(out)])
    assert sorted(p.name for p in out.iterdir()) == ["seed-1"]


def test_one_seed_and_a_group_never_share_a_directory(tmp_path, capsys):
    """Item 9: --seed and --seeds into the same --out, in either order, are refused."""
    single, group = tmp_path / "single", tmp_path / "group"
    assert cli.main([*TINY, "--seed", "0", "--out", str(single)]) == 0
    assert cli.main([*TINY, "--seeds", "0,1", "--out", str(group)]) == 0
    capsys.readouterr()
    listing = sorted(p.name for p in single.iterdir())
    assert "holds a one-seed run" in _refused(
        capsys, [*TINY, "--seeds", "0,1", "--out", str(single), "--resume"])
    assert "holds a group of seeds" in _refused(
        capsys, [*TINY, "--seed", "0", "--out", str(group), "--resume"])
    assert sorted(p.name for p in single.iterdir()) == listing


def test_resume_says_which_seed_starts_from_scratch(tmp_path, capsys):
    """Item 9: a seed without checkpoint.pt is trained from scratch, and stderr says so."""
    out = tmp_path / "group"
    assert cli.main([*TINY, "--seeds", "0,1", "--out", str(out)]) == 0
    (out / "seed-1" / "checkpoint.pt").unlink()
    capsys.readouterr()
    assert cli.main([*TINY, "--seeds", "0,1", "--out", str(out), "--resume"]) == 0
    err = capsys.readouterr().err
    assert f"{out / 'seed-1'}/checkpoint.pt does not exist: seed 1 starts from scratch" in err
    assert "seed 0 starts" not in err


@pytest.mark.parametrize(("extra", "message"), [
    (["--backend", "ray"], "--backend ray needs --train"),
    (["--ray-address", "foo"], "--ray-address needs --train"),
    (["--train", "--ray-address", "foo"], "--ray-address needs --backend ray"),
])
def test_reproduce_flags_that_would_do_nothing_are_refused(tmp_path, capsys, extra, message):
    """Item 10."""
    out = tmp_path / "R"
    err = _refused(capsys, ["reproduce", "--episodes", "1", "--workers", "1", "--quiet",
                            "--out", str(out), *extra])
    assert message in err and not out.exists()


@pytest.mark.parametrize(("extra", "message"), [
    (["--ray-address", "foo"], "--ray-address needs --backend ray"),
    (["--retrain-episodes", "3"], "--retrain-episodes needs --retrain"),
])
def test_sweep_flags_that_would_do_nothing_are_refused(tmp_path, capsys, extra, message):
    out = tmp_path / "S"
    err = _refused(capsys, ["sweep", "--axis", "mass=1x", "--methods", "random", "--out",
                            str(out), *extra])
    assert message in err and not out.exists()


def test_a_sweep_point_whose_physics_blows_up_is_refused_before_any_point(tmp_path, capsys,
                                                                          monkeypatch):
    """Item 11 (and MuJoCo's warning log is not left in the working directory)."""
    monkeypatch.chdir(tmp_path)
    err = _refused(capsys, ["sweep", "--axis", "added_mass.sway=41,1e308", "--methods",
                            "astar_orca", "--episodes", "2", "--out", "S"])
    assert "sweep point added_mass.sway=1e+308: the vessel's physics blows up" in err
    assert list(tmp_path.iterdir()) == []
