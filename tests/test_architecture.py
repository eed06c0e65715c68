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
