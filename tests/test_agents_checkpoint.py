"""Atomic writes (`agents.files`) and checkpoint loading errors."""

from __future__ import annotations

import os
import stat

import pytest
import torch

from agents.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from agents.files import atomic_write_text


def test_atomic_write_replaces_and_leaves_no_temp_files(tmp_path):
    path = tmp_path / "sub" / "metrics.csv"
    atomic_write_text(path, "a\n")
    atomic_write_text(path, "b\n")
    assert path.read_text() == "b\n"
    assert os.listdir(path.parent) == ["metrics.csv"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"step": torch.tensor(1)})

    class Unpicklable:
        def __reduce__(self):
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        save_checkpoint(path, {"step": Unpicklable()})
    assert load_checkpoint(path, required_keys=["step"])["step"].item() == 1
    assert os.listdir(tmp_path) == ["checkpoint.pt"]


def test_load_errors_name_the_file(tmp_path):
    path = tmp_path / "state.pt"
    torch.save([1, 2, 3], path)
    with pytest.raises(CheckpointError, match=r"state\.pt: holds a list, expected a dict"):
        load_checkpoint(path)
    save_checkpoint(path, {"a": 1})
    with pytest.raises(CheckpointError, match=r"state\.pt: missing entries \['b'\]"):
        load_checkpoint(path, required_keys=["a", "b"])
    path.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(CheckpointError, match=r"state\.pt: cannot be read, it is truncated"):
        load_checkpoint(path)


class Payload:
    """Runs a shell command when unpickled (if it ever were)."""

    def __reduce__(self):
        return (os.system, ("echo owned",))


@pytest.mark.parametrize("content", [{"a": object()}, {"a": Payload()}])
def test_a_refused_pickle_names_the_object_and_never_suggests_trusting_it(tmp_path, content):
    path = tmp_path / "state.pt"
    torch.save(content, path)
    with pytest.raises(CheckpointError, match=r"state\.pt: holds a pickled [\w.]+, not just "
                                              r"tensors.*refused.*arbitrary code") as info:
        load_checkpoint(path)
    message = str(info.value)
    assert "weights_only" not in message and "truncated" not in message and "\n" not in message


def test_a_target_that_is_not_a_regular_file_is_refused_and_kept(tmp_path):
    os.mkfifo(tmp_path / "pipe")
    with pytest.raises(ValueError, match=r"cannot write .*pipe: it is a named pipe, not a regular"):
        save_checkpoint(tmp_path / "pipe", {"step": torch.tensor(1)})
    assert stat.S_ISFIFO(os.lstat(tmp_path / "pipe").st_mode)
    assert os.listdir(tmp_path) == ["pipe"]
