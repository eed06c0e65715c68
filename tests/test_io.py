"""Output places: directories that cannot be made, probes, and locked output directories."""

from __future__ import annotations

import hashlib
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap

import pytest

from usv_mujoco.io import (
    LOCK_NAME,
    DirectoryInUseError,
    atomic_write_text,
    check_target,
    copy_tree,
    file_sha256,
    is_number,
    json_field,
    locked_directory,
    make_dir,
    read_json,
    tree_sha256,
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


def _special_files(folder) -> dict[str, os.PathLike]:
    """A named pipe and (as root) a character device in ``folder``, by kind."""
    made = {"named pipe": folder / "pipe"}
    os.mkfifo(made["named pipe"])
    if os.geteuid() == 0:
        made["character device"] = folder / "full"
        os.mknod(made["character device"], 0o600 | stat.S_IFCHR, os.makedev(1, 7))
    return made


def test_outputs_that_are_not_regular_files_are_refused_and_kept(tmp_path):
    for kind, path in _special_files(tmp_path).items():
        message = rf"cannot write {re.escape(str(path))}: it is a {kind}, not a regular file"
        with pytest.raises(ValueError, match=message):
            check_target(path)
        with pytest.raises(ValueError, match=message):
            atomic_write_text(path, "x")
        (tmp_path / f"link_to_{path.name}").symlink_to(path)
        with pytest.raises(ValueError, match=f"it is a {kind}"):
            atomic_write_text(tmp_path / f"link_to_{path.name}", "x")
        assert not stat.S_ISREG(os.lstat(path).st_mode)
    atomic_write_text(tmp_path / "dangling", "x")  # absent targets are still written
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    atomic_write_text(tmp_path / "link", "x")
    assert (tmp_path / "link").read_text() == "x"


def test_a_lock_that_is_a_link_is_refused_and_its_target_untouched(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / LOCK_NAME).symlink_to("../victim")
    with pytest.raises(ValueError, match=rf"cannot lock .*out: .*{LOCK_NAME} is a symbolic "
                                         r"link, not a regular file; remove it"):
        with locked_directory(tmp_path / "out"):
            pytest.fail("the linked lock was taken")
    assert victim.read_text() == "precious\n"
    (tmp_path / "out" / LOCK_NAME).unlink()
    os.mkfifo(tmp_path / "out" / LOCK_NAME)
    with pytest.raises(ValueError, match="is a named pipe, not a regular file"):
        with locked_directory(tmp_path / "out"):
            pytest.fail("the pipe was taken as a lock")


def test_reads_refuse_special_files_links_and_sizes_naming_the_file(tmp_path):
    for kind, path in _special_files(tmp_path).items():
        with pytest.raises(ValueError, match=rf"cannot read .*{path.name}: it is a {kind}"):
            read_json(path)
    (tmp_path / "data.json").write_text('{"a": 1}')
    (tmp_path / "link.json").symlink_to(tmp_path / "data.json")
    with pytest.raises(ValueError, match=r"cannot read .*link.json: it is a symbolic link"):
        read_json(tmp_path / "link.json")
    with pytest.raises(ValueError, match=r"data.json is 8 bytes, more than the 7 accepted"):
        read_json(tmp_path / "data.json", limit=7)
    assert read_json(tmp_path / "data.json", limit=8) == {"a": 1}
    with pytest.raises(FileNotFoundError):
        read_json(tmp_path / "absent.json")


@pytest.mark.parametrize(("text", "reason"), [
    ('{"a": ', "Expecting value"), ("[" * 100_000 + "]" * 100_000, "it nests too deeply"),
    (b"\xff", "can't decode"),
])
def test_json_that_does_not_parse_names_the_file(tmp_path, text, reason):
    path = tmp_path / "pieces.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ValueError, match=rf"{re.escape(str(path))} is not valid JSON \(.*"
                                         rf"{reason}") as info:
        read_json(path)
    assert "\n" not in str(info.value)


def test_json_fields_of_the_wrong_shape_name_file_and_field(tmp_path):
    path = tmp_path / "m.json"
    assert json_field(path, {"seed": 3}, "seed", lambda v: isinstance(v, int), "an int") == 3
    with pytest.raises(ValueError, match=r"m.json: field 'seed' is missing \(it must be an int"):
        json_field(path, {}, "seed", lambda v: isinstance(v, int), "an int")
    with pytest.raises(ValueError, match=r"m.json: field 'seed' must be an int, got '../x'"):
        json_field(path, {"seed": "../x"}, "seed", lambda v: isinstance(v, int), "an int")
    with pytest.raises(ValueError, match=r"m.json: expected a JSON object holding 'seed', got "
                                         r"\[\]"):
        json_field(path, [], "seed", lambda v: isinstance(v, int), "an int")
    assert is_number(0.5) and is_number(3) and not is_number(True) and not is_number("1")
    assert not is_number(float("nan"))


def test_copy_tree_refuses_links_and_special_files_before_copying(tmp_path):
    source = tmp_path / "policy"
    (source / "sub_agents" / "a").mkdir(parents=True)
    (source / "manifest.json").write_text("{}")
    (source / "sub_agents" / "a" / "q.pt").write_bytes(b"w")
    copy_tree(source, tmp_path / "copy", skip=("sub_agents",))
    assert sorted(os.listdir(tmp_path / "copy")) == ["manifest.json"]
    copy_tree(source, tmp_path / "full")
    assert (tmp_path / "full" / "sub_agents" / "a" / "q.pt").read_bytes() == b"w"
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "secret").write_text("s")
    for name, target in (("linked_file", tmp_path / "outside" / "secret"),
                         ("linked_dir", tmp_path / "outside")):
        (source / "sub_agents" / name).symlink_to(target)
        with pytest.raises(ValueError, match=rf"cannot copy .*policy: .*{name} is a symbolic "
                                             r"link; only regular files and directories"):
            copy_tree(source, tmp_path / name)
        assert not (tmp_path / name).exists()
        (source / "sub_agents" / name).unlink()
    os.mkfifo(source / "pipe")
    with pytest.raises(ValueError, match="pipe is a named pipe"):
        copy_tree(source, tmp_path / "with_pipe")


def test_tree_digests_change_with_any_file_and_refuse_links(tmp_path):
    (tmp_path / "a" / "sub").mkdir(parents=True)
    (tmp_path / "a" / "manifest.json").write_text("{}")
    (tmp_path / "a" / "sub" / "q.pt").write_bytes(b"w")
    before = tree_sha256(tmp_path / "a")
    assert file_sha256(tmp_path / "a" / "sub" / "q.pt") == hashlib.sha256(b"w").hexdigest()
    (tmp_path / "a" / "sub" / "q.pt").write_bytes(b"v")
    assert tree_sha256(tmp_path / "a") != before
    (tmp_path / "a" / "sub" / "q.pt").rename(tmp_path / "a" / "q.pt")  # same bytes, moved
    assert tree_sha256(tmp_path / "a") not in (before, tree_sha256(tmp_path / "a" / "sub"))
    (tmp_path / "a" / "linked").symlink_to(tmp_path / "a" / "sub")
    with pytest.raises(ValueError, match=r"cannot read .*linked: it is a symbolic link"):
        tree_sha256(tmp_path / "a")


def test_a_write_makes_its_directory_or_names_what_is_in_the_way(tmp_path):
    assert atomic_write_text(tmp_path / "a" / "b" / "out.json", "{}").read_text() == "{}"
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"cannot create directory .*file/sub: .*file is not a "
                                         r"directory"):
        atomic_write_text(tmp_path / "file" / "sub" / "out.json", "{}")
    with pytest.raises(FileNotFoundError, match=r"cannot write .*nowhere/out.json: directory "
                                                r".*nowhere does not exist"):
        check_target(tmp_path / "nowhere" / "out.json")  # a check creates nothing
    assert not (tmp_path / "nowhere").exists()
