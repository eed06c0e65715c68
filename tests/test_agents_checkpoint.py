"""Atomic writes and checkpoint loading errors."""

from __future__ import annotations

import os

import pytest
import torch

from agents.checkpoint import (
    CheckpointError,
    atomic_write_text,
    load_checkpoint,
    save_checkpoint,
)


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
    torch.save({"a": object()}, path)  # not loadable with weights_only=True
    with pytest.raises(CheckpointError, match=r"state\.pt: cannot be read"):
        load_checkpoint(path)
