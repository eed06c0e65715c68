"""Writing evaluation results: JSON reports and the reproduction report's pieces."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from agents.checkpoint import atomic_write_text


def json_safe(value: Any) -> Any:
    """JSON data: tuples become lists, NaN and inf become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def dumps(data: Any) -> str:
    """Indented, key-sorted JSON text of ``data`` (NaN and inf as null)."""
    return json.dumps(json_safe(data), indent=2, sort_keys=True) + "\n"


def write_json(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as indented JSON, atomically; the directory must exist."""
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"directory {path.parent} does not exist (for {path})")
    atomic_write_text(path, dumps(data))
