"""Write one API reference page per module of the packages, found by walking them on disk.

mkdocs-gen-files runs this at build time, so a module added, moved or renamed appears in the
reference without anyone editing a list; `SUMMARY.md` is the section's navigation
(mkdocs-literate-nav).
"""

from __future__ import annotations

from pathlib import Path

import mkdocs_gen_files

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("usv_mujoco", "agents")
"""The importable packages the reference documents."""


def modules(root: Path = ROOT) -> list[tuple[str, ...]]:
    """Every module of `PACKAGES` as its dotted parts, a package as its ``__init__``'s."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__main__" or any(part.startswith("_") and part != "__init__"
                                                for part in parts):
                continue
            found.append(parts[:-1] if parts[-1] == "__init__" else parts)
    return sorted(found)


def page(parts: tuple[str, ...], root: Path = ROOT) -> Path:
    """The reference page of a module: ``a/b.md``, or ``a/b/index.md`` for a package."""
    if (root / Path(*parts)).is_dir():
        return Path(*parts, "index.md")
    return Path(*parts).with_suffix(".md")


def main() -> None:
    nav = mkdocs_gen_files.Nav()
    for parts in modules():
        nav[parts] = page(parts).as_posix()
        with mkdocs_gen_files.open(Path("reference", page(parts)), "w") as handle:
            handle.write(f"::: {'.'.join(parts)}\n")
    with mkdocs_gen_files.open("reference/SUMMARY.md", "w") as handle:
        handle.writelines(nav.build_literate_nav())


if __name__ == "<run_path>":  # how mkdocs-gen-files runs it (runpy.run_path)
    main()
