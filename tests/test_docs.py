"""The manual (docs/, README.md): its generated tables equal what the code writes, its Python
examples run, and its API reference covers every module found on disk."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
_MARK = re.compile(r"<!-- test: (slow|skip) -->\s*\Z")


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


generate = _load("docs_generate", ROOT / "docs" / "generate.py")


def examples() -> list:
    """Every fenced ``python`` block of the README and the manual, as a pytest param named by
    its page and line; a block after ``<!-- test: slow -->`` is marked slow, after
    ``<!-- test: skip -->`` skipped."""
    found = []
    for page in generate.pages(ROOT):
        text = page.read_text()
        for match in _FENCE.finditer(text):
            line = text.count("\n", 0, match.start()) + 1
            mark = _MARK.search(text[:match.start()])
            marks = {"slow": [pytest.mark.slow],
                     "skip": [pytest.mark.skip(reason="marked skip in the page")]}.get(
                         mark[1] if mark else "", [])
            found.append(pytest.param(match[1], id=f"{page.relative_to(ROOT)}:{line}",
                                      marks=marks))
    return found


@pytest.mark.parametrize("code", examples())
def test_the_example_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["example"])
    exec(compile(code, "<docs example>", "exec"), {"__name__": "__main__"})


def test_the_generated_tables_equal_what_the_code_writes():
    assert generate.stale(ROOT) == []


def test_every_code_generated_table_lies_in_a_page():
    names = {name for page in generate.pages(ROOT) for name in generate.found(page.read_text())}
    assert set(generate._blocks()) <= names


def test_a_stale_or_unknown_table_is_named(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("<!-- rewards:start -->\nold\n<!-- rewards:end -->\n")
    (tmp_path / "docs" / "page.md").write_text(
        "<!-- nonsense:start -->\n<!-- nonsense:end -->\n"
        "<!-- speed-table:start -->\na\n<!-- speed-table:end -->\n")
    (tmp_path / "docs" / "other.md").write_text(
        "<!-- speed-table:start -->\nb\n<!-- speed-table:end -->\n")
    problems = generate.stale(tmp_path)
    assert problems[0] == "README.md: rewards"
    assert problems[1].startswith("docs/page.md: nonsense (unknown")
    assert problems[2] == "speed-table: its copies differ"
    generate.write(tmp_path)
    assert generate.found((tmp_path / "README.md").read_text())["rewards"].startswith(
        "| scene (eq.) |")


def test_the_reference_walks_every_module():
    reference = _load("docs_gen_reference", ROOT / "docs" / "gen_reference.py")
    modules = {".".join(parts) for parts in reference.modules()}
    on_disk = {".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
               for package in reference.PACKAGES for p in (ROOT / package).rglob("*.py")
               if p.name != "__main__.py"}
    assert modules == on_disk
    assert reference.page(("usv_mujoco", "suite")) == Path("usv_mujoco/suite/index.md")
    assert reference.page(("usv_mujoco", "io")) == Path("usv_mujoco/io.md")


def test_the_readme_is_a_front_page_with_ci_s_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    assert "pip install \".[dev]\" && pytest -n logical" in text
    assert "pip install . && usv-mujoco reproduce --out report" in text
    for link in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        assert "://" in link or (ROOT / link).is_file(), link
