"""Checkpoints: written atomically (`agents.files`), loaded with one clear error.

Checkpoints are loaded with ``torch.load(..., weights_only=True)``: they may hold tensors,
dicts, lists, tuples, strings and numbers, but no arbitrary pickled objects. A file that holds
one is refused with an error naming the object, never with torch's advice to retry with
``weights_only=False`` (which would run whatever code the file carries).
"""

from __future__ import annotations

import os
import pickle
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from agents.files import atomic_write


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable, or does not fit what it is loaded into."""

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        super().__init__(f"checkpoint {os.fspath(path)}: {problem}")
        self.path = Path(path)
        self.problem = problem


def save_checkpoint(path: str | os.PathLike[str], state: dict[str, Any]) -> None:
    """``torch.save`` ``state`` to ``path`` atomically."""
    import torch  # here, not above: `CheckpointError` alone loads no torch (the CLI's --help)

    atomic_write(path, lambda f: torch.save(state, f))


def load_checkpoint(
    path: str | os.PathLike[str], required_keys: Iterable[str] = ()
) -> dict[str, Any]:
    """Load a checkpoint dict, raising ``CheckpointError`` for any missing or damaged file."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "file does not exist")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for damaged files; report them all alike
        raise CheckpointError(path, describe_load_error(exc)) from exc
    if not isinstance(state, dict):
        raise CheckpointError(path, f"holds a {type(state).__name__}, expected a dict")
    missing = sorted(set(required_keys) - state.keys())
    if missing:
        raise CheckpointError(path, f"missing entries {missing}")
    return state


def describe_load_error(exc: Exception) -> str:
    """Why ``torch.load(..., weights_only=True)`` failed, in one line without torch's advice.

    A refused pickle names the object it holds; anything else is a damaged file, reported with
    the line of torch's message that says what it could not read.
    """
    text = str(exc).strip()
    if isinstance(exc, pickle.UnpicklingError) and text.startswith("Weights only load failed"):
        found = re.search(r"GLOBAL ([\w.]+)", text)
        if found:
            return (f"holds a pickled {found.group(1)}, not just tensors and plain data: "
                    "refused, since loading it could run arbitrary code")
        text = text.partition("WeightsUnpickler error:")[2].strip()  # after torch's advice
    first = text.splitlines()[0] if text else ""
    return f"cannot be read, it is truncated or corrupted ({type(exc).__name__}: {first})"
