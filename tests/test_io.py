"""Output places: directories that cannot be made, probes, and locked output directories."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap

import pytest

from usv_mujoco.io import (
    LOCK_NAME,
    DirectoryInUseError,
    atomic_write_text,
    check_target,
    locked_directory,
    make_dir,
)

LINUX = sys.platform.startswith("linux")  # sysfs refuses new files and folders, even to root


def test_make_dir_names_what_is_in_the_way(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"cannot use .*file as a directory: it is a file"):
        make_dir(tmp_path / "file")
    with pytest.raises(ValueError, match=r"cannot create directory .*file/sub/deeper: "
                                         r".*file is not a directory"):
        make_dir(tmp_path / "file" / "sub" / "deeper")
    assert make_dir(tmp_path / "a" / "b").is_dir()


@pytest.mark.skipif(not LINUX, reason="needs a place even root cannot write (sysfs)")
def test_unwritable_places_are_value_errors_before_any_work():
    with pytest.raises(ValueError, match=r"cannot create directory /sys/usv-mujoco-test"):
        make_dir("/sys/usv-mujoco-test")
    with pytest.raises(ValueError, match=r"cannot write /sys/usv-mujoco-test\.json"):
        check_target("/sys/usv-mujoco-test.json")  # os.access says yes here, the probe says no


def _holder(directory) -> subprocess.Popen:
    """Another process holding the lock of ``directory``, printing a line once it holds it."""
    code = textwrap.dedent(f"""
        import sys, time
        from usv_mujoco.io import locked_directory
        with locked_directory({str(directory)!r}):
            print("held", flush=True)
            time.sleep(120)
    """)
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "held"
    return process


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    holder = _holder(tmp_path / "run")
    try:
        with pytest.raises(DirectoryInUseError, match=rf"run is in use by another run \(pid "
                                                      rf"{holder.pid}: .*\); wait for it"):
            with locked_directory(tmp_path / "run"):
                pytest.fail("two writers held the same directory")
    finally:
        holder.kill()
        holder.wait()


def test_the_lock_of_a_killed_run_does_not_block(tmp_path):
    holder = _holder(tmp_path / "run")
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    assert (tmp_path / "run" / LOCK_NAME).exists()  # left behind by the kill...
    with locked_directory(tmp_path / "run") as held:  # ...but the kernel dropped its lock
        assert re.match(rf"pid {os.getpid()}: ", (held / LOCK_NAME).read_text())
    assert not (tmp_path / "run" / LOCK_NAME).exists()


def test_one_process_cannot_hold_a_directory_twice(tmp_path):
    with locked_directory(tmp_path):
        with pytest.raises(DirectoryInUseError, match=rf"pid {os.getpid()}"):
            with locked_directory(tmp_path):
                pass
    with locked_directory(tmp_path):  # released: free again
        pass


def test_the_lock_removes_temporary_files_of_killed_writes(tmp_path):
    leftovers = [tmp_path / ".checkpoint.pt.0123456789abcdef.tmp",
                 tmp_path / "policy" / ".q_network.pt.fedcba9876543210.tmp"]
    kept = [tmp_path / "notes.tmp", tmp_path / ".hidden", tmp_path / "other" /
            ".metrics.csv.0123456789abcdef.tmp"]
    for path in leftovers + kept:
        path.parent.mkdir(exist_ok=True)
        path.write_text("half a file")
    atomic_write_text(tmp_path / "metrics.csv", "episode\n")
    with locked_directory(tmp_path, subdirs=("policy",)):
        assert not any(p.exists() for p in leftovers)
        assert all(p.exists() for p in kept)  # not ours, or in a folder not named
    assert (tmp_path / "metrics.csv").read_text() == "episode\n"
