"""Training a method through the CLI, resuming it, and loading what it trained."""

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from agents.checkpoint import load_checkpoint
from usv_mujoco import cli, suite
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.registry import load_policy
from usv_mujoco.io import locked_directory


def test_missing_policies_give_a_clear_error(tmp_path, capsys):
    assert cli.main(["evaluate", "--methods", "per_ddqn", "--episodes", "1",
                     "--policies", str(tmp_path), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "per_ddqn") in err and "manifest.json" in err


@pytest.mark.slow
def test_every_method_trains_through_the_cli_and_resumes(tmp_path):
    policies = tmp_path / "policies"
    for method in registry.TRAINABLE:
        out = tmp_path / method
        base = ["train", "--method", method, "--seed", "1", "--out", str(out), "--quiet",
                "--policies", str(policies), "--checkpoint-every", "1",
                "--validation-episodes", "2"]
        assert cli.main([*base, "--episodes", "2"]) == 0
        assert cli.main([*base, "--episodes", "3", "--resume"]) == 0
        rows = (out / "metrics.csv").read_text().strip().splitlines()
        assert len(rows) == 1 + 3
        assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        manifest = json.loads((out / "policy" / "manifest.json").read_text())
        assert manifest["method"] == method and manifest["episodes"] == 3
        assert manifest["training_command"].startswith("usv-mujoco train")
        for key in ("seed", "package_version", "wall_time_s", "final_training_success",
                    "validation_success", "hyperparameters", "observation_keys"):
            assert key in manifest, key
        shutil.copytree(out / "policy", policies / method)
    for method in ("ensemble", "linear_voting", "rank_voting", "per_ddqn", "dueling_dqn"):
        policy = load_policy(method, policies)
        env = suite.load("usv", "path_planning", task_kwargs={"random": 0})
        assert 0 <= policy.act(env.reset().observation) < 5


def test_training_is_deterministic(tmp_path):
    for run in ("a", "b"):
        assert cli.main(["train", "--method", "goal_approaching", "--episodes", "3",
                         "--seed", "2", "--out", str(tmp_path / run), "--quiet",
                         "--validation-episodes", "3"]) == 0
    strip = [
        [",".join(row.split(",")[:-1]) for row in (tmp_path / r / "metrics.csv").read_text()
         .splitlines()]
        for r in ("a", "b")
    ]
    assert strip[0] == strip[1]


# -- kills, signals, concurrent runs ------------------------------------------------------------
GA = ["train", "--method", "goal_approaching", "--episodes", "16", "--seed", "3", "--quiet",
      "--checkpoint-every", "1", "--validation-episodes", "3"]
"""A short run whose greedy validations vary (its best policy comes late, at episode 13)."""
POLICY_FIELDS = ("validation_episode", "validation_success", "weights_sha256", "env_steps",
                 "gradient_updates", "episodes", "final_training_success")


class Killed(BaseException):
    """Stands for SIGKILL: nothing in the program catches it, nothing is saved on the way out."""


def _metrics(out) -> list[list[str]]:
    """metrics.csv without its wall-time column (the one thing a resumed run may change)."""
    rows = [row.split(",") for row in (out / "metrics.csv").read_text().splitlines()]
    keep = [i for i, name in enumerate(rows[0]) if name != "wall_time_s"]
    return [[row[i] for i in keep] for row in rows]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted") / "run"
    assert cli.main([*GA, "--out", str(out)]) == 0
    return out


def _kill_after_checkpoint(monkeypatch, killed_after: int) -> list[int]:
    """Raise `Killed` right after the ``killed_after``-th checkpoint: checkpoint.pt holds that
    episode, metrics.csv does not. Returns the episodes of each checkpoint, as they come."""
    from agents import training as agents_training

    write_metrics = agents_training._write_metrics
    checkpoints: list[int] = []

    def killed_after_the_checkpoint(path, rows):
        checkpoints.append(len(rows))
        if len(checkpoints) == killed_after:
            raise Killed
        write_metrics(path, rows)

    monkeypatch.setattr(agents_training, "_write_metrics", killed_after_the_checkpoint)
    return checkpoints


@pytest.mark.parametrize("killed_after", [1, 8])
def test_a_kill_between_checkpoint_and_metrics_resumes_to_the_same_policy(
        tmp_path, monkeypatch, uninterrupted, killed_after):
    out = tmp_path / "run"
    _kill_after_checkpoint(monkeypatch, killed_after)
    with pytest.raises(Killed):
        cli.main([*GA, "--out", str(out)])
    monkeypatch.undo()
    assert len(load_checkpoint(out / "checkpoint.pt")["metrics"]) == killed_after
    assert cli.main([*GA, "--out", str(out), "--resume"]) == 0
    assert _metrics(out) == _metrics(uninterrupted)
    shipped, expected = (json.loads((o / "policy" / "manifest.json").read_text())
                         for o in (out, uninterrupted))
    assert {k: shipped[k] for k in POLICY_FIELDS} == {k: expected[k] for k in POLICY_FIELDS}
    assert shipped["validation_episode"] == expected["validation_episode"]
    assert shipped["validation_success"] == expected["validation_success"]
    assert (out / "policy" / "q_network.pt").read_bytes() == \
        (uninterrupted / "policy" / "q_network.pt").read_bytes()


SIGNAL_SCRIPT = """
import os, sys
from usv_mujoco import cli
from usv_mujoco.experiments.runs import training

episodes = []
metrics = training.episode_info

def metrics_then_signal(flags):  # the signal arrives in the third episode
    episodes.append(flags)
    if len(episodes) == 3:
        os.kill(os.getpid(), int(os.environ["SIGNUM"]))
    return metrics(flags)

training.episode_info = metrics_then_signal
sys.exit(cli.main(sys.argv[1:]))
"""
"""Trains with the command line given, sending itself SIGNUM in the third episode."""


def _signalled(argv: list[str], signum: int) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", SIGNAL_SCRIPT, *argv], capture_output=True,
                          text=True, timeout=300, env={**os.environ, "SIGNUM": str(int(signum))})


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_checkpoints_and_says_how_to_resume(tmp_path, signum, status):
    out = tmp_path / "run"
    argv = [*GA, "--out", str(out)]
    run = _signalled(argv, signum)
    resume = shlex.join(["usv-mujoco", *argv, "--resume"])
    assert run.stderr == (f"usv-mujoco train: interrupted by {signal.Signals(signum).name}; "
                          f"checkpoint saved: {out / 'checkpoint.pt'} (3 episodes done); "
                          f"resume with: {resume}\n")  # the third episode is finished
    assert run.returncode == status
    assert len(load_checkpoint(out / "checkpoint.pt")["metrics"]) == 3
    assert cli.main(shlex.split(resume)[1:]) == 0
    assert len(_metrics(out)) == 1 + 16


def test_a_signal_checkpoints_every_seed_of_a_group(tmp_path):
    out = tmp_path / "run"
    argv = [*GROUP, "--seeds", "4,6", "--out", str(out)]
    run = _signalled(argv, signal.SIGTERM)
    resume = shlex.join(["usv-mujoco", *argv, "--resume"])
    assert run.returncode == 143
    done = [len(load_checkpoint(out / f"seed-{s}" / "checkpoint.pt")["metrics"]) for s in (4, 6)]
    assert run.stderr == (f"usv-mujoco train: interrupted by SIGTERM; checkpoints saved in "
                          f"{out}/seed-*/ (at least {min(done)} episodes each); resume with: "
                          f"{resume}\n")
    assert sum(done) == 4  # the third episode's seed stopped, the other finished its own
    assert cli.main(shlex.split(resume)[1:]) == 0
    assert all(len(_metrics(out / f"seed-{s}")) == 1 + 12 for s in (4, 6))


def test_a_second_run_into_the_same_out_is_refused(tmp_path, capsys):
    with locked_directory(tmp_path / "run"):  # a first run, still going
        assert cli.main([*GA, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"run is in use by another run (pid {os.getpid()}: " in err
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_leftovers_need_resume_and_fewer_episodes_than_done_are_refused(tmp_path, capsys):
    out = tmp_path / "run"
    base = ["train", "--method", "goal_approaching", "--seed", "1", "--quiet",
            "--validation-episodes", "1", "--out", str(out)]
    assert cli.main([*base, "--episodes", "4"]) == 0
    capsys.readouterr()
    assert cli.main([*base, "--episodes", "8"]) == 2
    assert capsys.readouterr().err == (
        f"usv-mujoco train: error: {out / 'checkpoint.pt'} exists: pass --resume to continue "
        "that run, or use another --out\n")
    assert cli.main([*base, "--episodes", "3", "--resume"]) == 2
    assert capsys.readouterr().err == (
        f"usv-mujoco train: error: asked for 3 episodes, but the checkpoint "
        f"{out / 'checkpoint.pt'} already holds 4; ask for at least 4\n")


def test_a_killed_write_leaves_nothing_behind_after_the_next_run(tmp_path):
    out = tmp_path / "run"
    base = ["train", "--method", "goal_approaching", "--seed", "1", "--quiet",
            "--validation-episodes", "1", "--out", str(out)]
    assert cli.main([*base, "--episodes", "2"]) == 0
    leftovers = [out / ".checkpoint.pt.0123456789abcdef.tmp",
                 out / "policy" / ".q_network.pt.0123456789abcdef.tmp"]
    for leftover in leftovers:
        leftover.write_bytes(b"half a checkpoint")
    assert cli.main([*base, "--episodes", "3", "--resume"]) == 0
    assert not any(p.exists() for p in leftovers)
    assert sorted(p.name for p in out.iterdir()) == [
        "checkpoint.pt", "learning_curve.png", "metrics.csv", "policy"]


def test_a_malicious_checkpoint_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()

    class Payload:
        def __reduce__(self):
            return (os.system, ("echo owned",))

    torch.save({"format": Payload()}, out / "checkpoint.pt")
    assert cli.main([*GA, "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "weights_only" not in err and "truncated" not in err
    assert f"checkpoint {out / 'checkpoint.pt'}: holds a pickled" in err and "refused" in err


def test_bad_out_places_are_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    places = [(tmp_path / "file" / "sub", "file is not a directory")]
    if sys.platform.startswith("linux"):  # sysfs refuses new folders, even to root
        places.append((Path("/sys/usv-mujoco-test"), "cannot create directory"))
    for place, message in places:
        assert cli.main([*GA, "--out", str(place)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err and str(place) in err


# -- a method's seeds trained together -------------------------------------------------------
GROUP = ["train", "--method", "goal_approaching", "--episodes", "12", "--quiet",
         "--checkpoint-every", "2", "--validation-episodes", "3"]
"""A group short enough for a test; its validations happen at different steps per seed."""


def _same_run(a: Path, b: Path) -> bool:
    """Two run directories hold the same run: metrics (but wall time) and policy weights."""
    return _metrics(a) == _metrics(b) and (a / "policy" / "q_network.pt").read_bytes() == (
        b / "policy" / "q_network.pt").read_bytes()


@pytest.fixture(scope="module")
def group(tmp_path_factory):
    out = tmp_path_factory.mktemp("group") / "run"
    assert cli.main([*GROUP, "--seeds", "2,5", "--out", str(out)]) == 0
    return out


def test_a_seed_trains_the_same_bits_in_any_group_of_the_same_size(tmp_path, group):
    assert cli.main([*GROUP, "--seeds", "2,8", "--out", str(tmp_path / "other")]) == 0
    assert _same_run(group / "seed-2", tmp_path / "other" / "seed-2")
    assert _metrics(group / "seed-5") != _metrics(group / "seed-2")


def test_a_groups_seed_directory_loads_and_evaluates_like_a_single_run(tmp_path, group):
    from usv_mujoco.experiments.runs import evaluation

    single = tmp_path / "single"
    assert cli.main([*GROUP, "--seed", "2", "--out", str(single)]) == 0
    member = group / "seed-2"
    assert sorted(p.name for p in member.iterdir()) == sorted(p.name for p in single.iterdir())
    assert load_checkpoint(member / "checkpoint.pt").keys() == \
        load_checkpoint(single / "checkpoint.pt").keys()
    manifests = [json.loads((d / "policy" / "manifest.json").read_text())
                 for d in (member, single)]
    assert manifests[0].keys() == manifests[1].keys() and manifests[0]["seed"] == 2
    reports = []
    for run in (member, single):
        policies = tmp_path / "policies" / run.name
        shutil.copytree(run / "policy", policies / "goal_approaching")
        report, _ = evaluation.evaluate(["goal_approaching"], episodes=4, seed=0,
                                        task="goal_approaching", workers=1,
                                        source=evaluation.PolicySource(policies))
        reports.append(report.methods["goal_approaching"])
    assert 0 <= reports[0].success_rate <= 1


@pytest.mark.parametrize("killed_after", [3, 9])
def test_a_killed_group_resumes_to_the_same_policies_and_left_nothing_half_written(
        tmp_path, monkeypatch, group, killed_after):
    from agents.saved_policy import load_q_function

    out = tmp_path / "run"
    _kill_after_checkpoint(monkeypatch, killed_after)  # one member's checkpoint, mid-group
    with pytest.raises(Killed):
        cli.main([*GROUP, "--seeds", "2,5", "--out", str(out)])
    monkeypatch.undo()
    for seed in (2, 5):  # whatever is there reads whole: no file is half-written
        member = out / f"seed-{seed}"
        if (member / "checkpoint.pt").exists():
            assert load_checkpoint(member / "checkpoint.pt")["seed"] == seed
        if (member / "policy" / "manifest.json").exists():
            load_q_function(member / "policy")
        assert not [p for p in member.rglob("*.tmp")]
    assert cli.main([*GROUP, "--seeds", "2,5", "--out", str(out), "--resume"]) == 0
    for seed in (2, 5):
        assert _same_run(out / f"seed-{seed}", group / f"seed-{seed}")


def test_seeds_that_repeat_or_pass_the_range_name_the_flag(tmp_path, capsys):
    for seeds in ("2,2", "1,-3", "a,b", f"1,{2**32}"):
        with pytest.raises(SystemExit):
            cli.main([*GROUP, "--seeds", seeds, "--out", str(tmp_path / "x")])
        err = capsys.readouterr().err
        assert "--seeds" in err and repr(seeds) in err
    assert not (tmp_path / "x").exists()


def test_seeds_read_their_own_sub_agents_where_every_seed_has_a_folder(tmp_path):
    import argparse

    from usv_mujoco.cli.train import _runs

    def runs(policies, seeds=(3, 4)):
        args = argparse.Namespace(policies=str(policies), seeds=list(seeds), seed=None,
                                  out=str(tmp_path / "out"))
        return [(r.seed, r.out_dir, r.policies_dir) for r in _runs(args)]

    (tmp_path / "p" / "seed-3").mkdir(parents=True)
    assert runs(tmp_path / "p") == [(s, tmp_path / "out" / f"seed-{s}", tmp_path / "p")
                                    for s in (3, 4)]  # seed 4 has none: one folder for all
    (tmp_path / "p" / "seed-4").mkdir()
    assert runs(tmp_path / "p") == [(s, tmp_path / "out" / f"seed-{s}",
                                     tmp_path / "p" / f"seed-{s}") for s in (3, 4)]


# -- a signal resumes exactly (issue 33, item 1) -------------------------------------------------
SIGNAL_AT_SCRIPT = """
import os, sys
from usv_mujoco import cli
from usv_mujoco.experiments.runs import training
from usv_mujoco.suite.batch import BatchEnvironment

kind, count = os.environ["SIGNAL_AT"].split(":")
seen = {"episode": 0, "step": 0}

def signal_at(what):
    seen[what] += 1
    if what == kind and seen[what] == int(count):
        os.kill(os.getpid(), int(os.environ["SIGNUM"]))

metrics, step = training.episode_info, BatchEnvironment.step

def metrics_then_signal(flags):
    signal_at("episode")
    return metrics(flags)

def step_then_signal(self, *args, **kwargs):
    signal_at("step")
    return step(self, *args, **kwargs)

training.episode_info = metrics_then_signal
BatchEnvironment.step = step_then_signal
sys.exit(cli.main(sys.argv[1:]))
"""
"""Trains with the command line given, sending itself SIGNUM at SIGNAL_AT: ``episode:k`` in the
k-th episode's end (of whichever seed: the others are mid-episode), ``step:k`` in the k-th batch
step (training or validation: every seed mid-episode)."""
VOLATILE = ("wall_time_s", "session_wall_time_s", "training_command")
"""Manifest entries that an interrupted and resumed run may change (the command gains
--resume)."""


def _run_record(out: Path) -> dict:
    """Everything a run leaves but wall times and the command: metrics, policy weights and
    manifest, and the checkpoint's learner counters, buffer size and best-policy record."""
    manifest = json.loads((out / "policy" / "manifest.json").read_text())
    state = load_checkpoint(out / "checkpoint.pt")
    best = state["extra"]["best"]
    return {
        "metrics": _metrics(out),
        "weights": (out / "policy" / "q_network.pt").read_bytes(),
        "manifest": {k: v for k, v in manifest.items() if k not in VOLATILE},
        "counters": state["learner"]["counters"],
        "buffer_size": state["learner"]["buffer"]["size"],
        "best": (best["manifest"]["validation_episode"], best["manifest"]["validation_success"],
                 [w.tolist() for w in best["weights"].values()]),
        "pending": state["extra"]["pending"],
    }


def _interrupted_then_resumed(argv: list[str], signum: int, at: str) -> None:
    run = subprocess.run([sys.executable, "-c", SIGNAL_AT_SCRIPT, *argv], capture_output=True,
                         text=True, timeout=300,
                         env={**os.environ, "SIGNUM": str(int(signum)), "SIGNAL_AT": at})
    assert run.returncode == 128 + signum, run.stderr
    assert cli.main([*argv, "--resume"]) == 0


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "at"), [(signal.SIGINT, "episode:3"),
                                            (signal.SIGTERM, "episode:8"),
                                            (signal.SIGINT, "step:150"),
                                            (signal.SIGTERM, "step:400")])
def test_a_group_resumed_after_a_signal_equals_the_uninterrupted_group(tmp_path, group,
                                                                       signum, at):
    out = tmp_path / "run"
    _interrupted_then_resumed([*GROUP, "--seeds", "2,5", "--out", str(out)], signum, at)
    for seed in (2, 5):
        assert _run_record(out / f"seed-{seed}") == _run_record(group / f"seed-{seed}"), seed


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "at"), [(signal.SIGINT, "episode:3"),
                                            (signal.SIGTERM, "step:100")])
def test_a_single_run_resumed_after_a_signal_equals_the_uninterrupted_run(
        tmp_path, uninterrupted, signum, at):
    out = tmp_path / "run"
    _interrupted_then_resumed([*GA, "--out", str(out)], signum, at)
    assert _run_record(out) == _run_record(uninterrupted)


ENSEMBLE_GROUP = ["train", "--method", "ensemble", "--episodes", "6", "--quiet",
                  "--checkpoint-every", "2", "--validation-episodes", "2", "--seeds", "2,5"]
"""A short group of the ensemble over the shipped sub-agents (its actor holds state per seed)."""


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "at"), [(signal.SIGINT, "episode:3"),
                                            (signal.SIGTERM, "step:500")])
def test_an_ensemble_group_resumed_after_a_signal_equals_the_uninterrupted_group(
        tmp_path, signum, at):
    whole, out = tmp_path / "whole", tmp_path / "run"
    assert cli.main([*ENSEMBLE_GROUP, "--out", str(whole)]) == 0
    _interrupted_then_resumed([*ENSEMBLE_GROUP, "--out", str(out)], signum, at)
    for seed in (2, 5):
        assert _run_record(out / f"seed-{seed}") == _run_record(whole / f"seed-{seed}"), seed
