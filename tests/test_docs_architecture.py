"""docs/architecture.md matches the tree: every package it names exists, every package is named."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "architecture.md").read_text()


def _table_paths() -> list[str]:
    """The first cell of every row of the layer table, e.g. ``python/adacorl/amm/``."""
    return re.findall(r"^\| `([^`]+)` \|", DOC, re.M)


def test_every_named_folder_or_file_exists():
    paths = _table_paths()
    assert len(paths) > 10
    for p in paths:
        where = ROOT / p if "/" in p else ROOT / "python" / "adacorl" / p
        assert where.exists(), f"docs/architecture.md names {p}, which is not in the tree"


def test_every_python_package_is_described():
    named = {p.rstrip("/") for p in _table_paths()}
    pkg_root = ROOT / "python" / "adacorl"
    for init in sorted(pkg_root.rglob("__init__.py")):
        pkg = init.parent
        if pkg == pkg_root or "__pycache__" in pkg.parts:
            continue
        rel = pkg.relative_to(ROOT).as_posix()
        assert rel in named, f"{rel} has no row in docs/architecture.md"


def test_every_file_it_cites_exists():
    for path in set(re.findall(r"`((?:python|crates|tests|docs)/[\w/.<>-]+\.(?:py|rs|pyi|md))`", DOC)):
        if "<" in path:
            continue
        assert (ROOT / path).exists(), f"docs/architecture.md cites {path}, which is not in the tree"
