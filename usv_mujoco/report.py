"""Writing evaluation results: JSON reports and the reproduction report's pieces."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from agents.checkpoint import atomic_write_text


def _clean(value: Any) -> Any:
    """JSON-safe: NaN and inf become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def write_json(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as indented JSON, atomically; the directory must exist."""
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"directory {path.parent} does not exist (for {path})")
    atomic_write_text(path, json.dumps(_clean(data), indent=2, sort_keys=True) + "\n")
