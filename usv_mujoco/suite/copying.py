"""Pickled state for environments whose objects hold modules: a module travels by its name.

The scene logic's autopilot keeps its array namespace (the ``numpy`` module) as an attribute,
and neither `pickle` nor `copy.deepcopy` accepts a module. `dumps` pickles a state with every
module replaced by its import name and `loads` imports it back, so a task or a batch pickles and
deep-copies (``__getstate__`` returns these bytes) into a twin that shares only modules.
"""

from __future__ import annotations

import importlib
import io
import pickle
import types
from typing import Any


class _Pickler(pickle.Pickler):
    def persistent_id(self, obj: Any) -> str | None:
        return obj.__name__ if isinstance(obj, types.ModuleType) else None


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid: str) -> types.ModuleType:
        return importlib.import_module(pid)


def dumps(state: Any) -> bytes:
    """``state`` pickled, modules by name."""
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(state)
    return buffer.getvalue()


def loads(data: bytes) -> Any:
    """The state `dumps` pickled, its modules imported."""
    return _Unpickler(io.BytesIO(data)).load()
