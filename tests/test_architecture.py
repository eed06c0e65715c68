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
MAX_FUNCTION_LINES = 60
MAX_PARAMETERS = 8
"""Parameters but ``self``/``cls``; dataclass constructors, which are generated, are not
counted."""
def _relative(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("path", SOURCES, ids=_relative)
def test_modules_are_small(path):
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_MODULE_LINES, f"{_relative(path)} is too long ({lines} lines)"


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


def test_functions_stay_within_60_lines_and_8_parameters():
    over = {key: size for key, size in _sizes().items()
            if size[0] > MAX_FUNCTION_LINES or size[1] > MAX_PARAMETERS}
    assert not over, (f"functions over {MAX_FUNCTION_LINES} lines or {MAX_PARAMETERS} "
                      f"parameters (name: lines, parameters): {over}")


def _imports_torch(code: str) -> bool:
    probe = f"{code}\nimport sys\nprint('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return out.stdout.strip().splitlines()[-1] == "True"


@pytest.mark.parametrize("module", ["usv_mujoco", "usv_mujoco.suite", "usv_mujoco.vessel",
                                    "usv_mujoco.render", "usv_mujoco.experiments.methods.registry"])
def test_physics_suite_and_registry_import_without_torch(module):
    assert not _imports_torch(f"import {module}")


def test_cli_help_imports_no_torch():
    code = ("import contextlib, io\nfrom usv_mujoco import cli\n"
            "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
            "    cli.main(['--help'])")
    assert not _imports_torch(code)


def test_every_package_installs():
    """A non-editable ``pip install .`` installs the packages pyproject.toml lists, not the
    folders found: a package left out of the list imports from the checkout and nowhere else."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(init.parent.relative_to(ROOT).parts)
             for top in ("usv_mujoco", "agents") for init in (ROOT / top).rglob("__init__.py")}
    assert found - listed == set(), f"packages missing from pyproject.toml: {found - listed}"
