"""The layout is a checked contract: small modules and functions, no torch below experiments.

The import layering itself is checked by ``lint-imports`` (contracts in pyproject.toml), which
CI runs next to ruff; these tests check what it cannot.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted([*(ROOT / "usv_mujoco").rglob("*.py"), *(ROOT / "agents").rglob("*.py")])
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
SMALL_FUNCTION_LINES = 60
MAX_PARAMETERS = 8
OVER_LIMITS: dict[str, tuple[int, int]] = {
    "usv_mujoco/world/orca.py:_step_crowds": (9, 12),
    "usv_mujoco/world/orca.py:new_velocity": (15, 12),
    "usv_mujoco/world/orca.py:orca_lines": (53, 9),
    "usv_mujoco/world/orca.py:step": (62, 12),
    "usv_mujoco/world/orca_arguments.py:validate": (28, 11),
    "usv_mujoco/world/traffic.py:_move_crowds": (6, 9),
    "usv_mujoco/world/traffic.py:_start_crowds": (18, 11),
}
"""``path:function`` -> (lines, parameters) of each function still over `SMALL_FUNCTION_LINES`
or `MAX_PARAMETERS` (issue 24: mostly numba kernels that take their arrays one by one). None of
them may grow, no other function may join them, and one brought under both limits leaves this
list."""


def _relative(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("path", SOURCES, ids=_relative)
def test_modules_and_functions_are_small(path):
    text = path.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_MODULE_LINES, f"{_relative(path)} is too long"
    long = [
        f"{node.name} ({node.end_lineno - node.lineno + 1} lines)"
        for node in ast.walk(ast.parse(text))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, f"{_relative(path)}: functions over {MAX_FUNCTION_LINES} lines: {long}"


def _sizes() -> dict[str, tuple[int, int]]:
    """``path:function`` -> (lines, parameters but self/cls) of every function in the sources."""
    sizes: dict[str, tuple[int, int]] = {}
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                args = node.args
                count = (len(args.posonlyargs) + len(args.args) + len(args.kwonlyargs)
                         + bool(args.vararg) + bool(args.kwarg))
                if args.args and args.args[0].arg in ("self", "cls"):
                    count -= 1
                key = f"{_relative(path)}:{node.name}"
                size = (node.end_lineno - node.lineno + 1, count)
                sizes[key] = max(size, sizes.get(key, (0, 0)))
    return sizes


def test_functions_stay_within_60_lines_and_8_parameters_or_do_not_grow():
    over = {key: size for key, size in _sizes().items()
            if size[0] > SMALL_FUNCTION_LINES or size[1] > MAX_PARAMETERS}
    new = sorted(set(over) - set(OVER_LIMITS))
    assert not new, (f"functions over {SMALL_FUNCTION_LINES} lines or {MAX_PARAMETERS} "
                     f"parameters: {[(k, over[k]) for k in new]}")
    grown = [(k, OVER_LIMITS[k], size) for k, size in over.items() if k in OVER_LIMITS
             and (size[0] > max(OVER_LIMITS[k][0], SMALL_FUNCTION_LINES)
                  or size[1] > max(OVER_LIMITS[k][1], MAX_PARAMETERS))]
    assert not grown, f"functions grew (name, listed, now): {grown}"
    done = sorted(set(OVER_LIMITS) - set(over))
    assert not done, f"within both limits now, remove from OVER_LIMITS: {done}"


def _imports_torch(code: str) -> bool:
    probe = f"{code}\nimport sys\nprint('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return out.stdout.strip().splitlines()[-1] == "True"


@pytest.mark.parametrize("module", ["usv_mujoco", "usv_mujoco.suite", "usv_mujoco.vessel",
                                    "usv_mujoco.render", "usv_mujoco.experiments.registry"])
def test_physics_suite_and_registry_import_without_torch(module):
    assert not _imports_torch(f"import {module}")


def test_cli_help_imports_no_torch():
    code = ("import contextlib, io\nfrom usv_mujoco import cli\n"
            "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
            "    cli.main(['--help'])")
    assert not _imports_torch(code)
