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


# --- the import rules -------------------------------------------------------------------
# The "may import" column of the layer table is the rule; pyproject.toml's import-linter
# contracts must say the same, and `lint-imports` must keep them all. Imports that
# `TYPE_CHECKING` guards are not imports at run time and are left out (as the contracts
# do).

import ast  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
import tomllib  # noqa: E402

import grimp  # noqa: E402
import pytest  # noqa: E402
from importlinter.cli import lint_imports  # noqa: E402

HELPERS = {"errors", "_validate", "_io", "_readers", "_core"}


def _package(path: str) -> str:
    """``python/adacorl/amm/`` -> ``amm``; ``metrics.py`` -> ``metrics``."""
    return path.removeprefix("python/adacorl/").rstrip("/").removesuffix(".py").replace("/", ".")


def _rules() -> dict[str, list[str] | None]:
    """Each top-level package's "may import" list from the table; ``None``: "everything
    above" (any package of a lower row)."""
    rules: dict[str, list[str] | None] = {}
    for path, may in re.findall(r"^\| `([^`]+)` \|.*\| ([^|]+) \|$", DOC, re.M):
        pkg = _package(path)
        if "." in pkg:
            continue  # amm/learners, amm/cvi: inside amm, whose row covers them
        if may.strip().startswith("everything above"):
            rules[pkg] = None
        else:
            rules[pkg] = [_package(x) for x in re.findall(r"`([^`]+)`", may)]
    return rules


def _contracts() -> dict[str, dict]:
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    return {c["source_modules"][0].removeprefix("adacorl."): c for c in tool["contracts"]}


def test_the_contracts_say_what_the_table_says():
    rules, contracts = _rules(), _contracts()
    order = list(rules)
    assert len(rules) >= 14 and set(rules) == set(contracts), (sorted(rules), sorted(contracts))
    everything = set(order) | {"demo"}
    for pkg, may in rules.items():
        c = contracts[pkg]
        assert c["type"] == "forbidden" and c.get("allow_indirect_imports") is True, pkg
        forbidden = {m.removeprefix("adacorl.") for m in c["forbidden_modules"]}
        if may is None:  # everything above: only the rows below it are forbidden
            below = set(order[order.index(pkg) + 1:]) | {"demo"}
            below -= {"experiments", "viz"}  # one layer in practice (the doc says why)
            assert forbidden == below, (pkg, sorted(forbidden), sorted(below))
        else:
            assert set(may) <= everything, (pkg, may)
            assert forbidden == everything - {pkg} - set(may), (pkg, sorted(forbidden))


def test_lint_imports_keeps_every_layer_rule():
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True,
                        no_logo=True) == 0


def _graph() -> grimp.ImportGraph:
    return grimp.build_graph("adacorl", exclude_type_checking_imports=True, cache_dir=None)


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """The groups of modules that import each other (strongly connected, more than one)."""
    edges = {m: graph.find_modules_directly_imported_by(m) for m in graph.modules}
    reach: dict[str, set[str]] = {}
    for m in edges:
        seen, todo = set(), [m]
        while todo:
            for n in edges.get(todo.pop(), ()):
                if n not in seen:
                    seen.add(n)
                    todo.append(n)
        reach[m] = seen
    groups, done = [], set()
    for m in sorted(edges):
        if m in done or m not in reach[m]:
            continue
        group = sorted(n for n in reach[m] if m in reach.get(n, ()))
        done.update(group)
        groups.append(group)
    return groups


def test_no_python_module_imports_itself_through_others():
    assert _cycles(_graph()) == []


def test_experiments_and_viz_import_each_other_only_inside_functions():
    graph = _graph()
    for a, b in (("experiments", "viz"), ("viz", "experiments")):
        for m in sorted(graph.find_children(f"adacorl.{a}") | {f"adacorl.{a}"}):
            for n in graph.find_modules_directly_imported_by(m):
                if not n.startswith(f"adacorl.{b}"):
                    continue
                src = (ROOT / "python" / Path(*m.split("."))).with_suffix(".py")
                if not src.exists():
                    src = src.with_suffix("") / "__init__.py"
                top = {node.lineno for node in ast.parse(src.read_text()).body
                       if isinstance(node, (ast.Import, ast.ImportFrom))}
                for d in graph.get_import_details(importer=m, imported=n):
                    assert d["line_number"] not in top, (
                        f"{m} imports {n} at module level (line {d['line_number']})")


@pytest.fixture()
def toy_package(tmp_path, monkeypatch):
    """A package ``toylayers`` with a low and a high layer, on ``sys.path``."""
    pkg = tmp_path / "toylayers"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "low.py").write_text("X = 1\n")
    (pkg / "high.py").write_text("from .low import X\n")
    (tmp_path / "contracts.toml").write_text(textwrap.dedent("""
        [tool.importlinter]
        root_package = "toylayers"
        [[tool.importlinter.contracts]]
        name = "low imports only the helpers"
        type = "forbidden"
        source_modules = ["toylayers.low"]
        forbidden_modules = ["toylayers.high"]
        allow_indirect_imports = true
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield pkg
    for name in [m for m in sys.modules if m.startswith("toylayers")]:
        del sys.modules[name]


def test_a_broken_layer_rule_and_a_cycle_are_caught(toy_package, capsys):
    config = str(toy_package.parent / "contracts.toml")
    graph = grimp.build_graph("toylayers", cache_dir=None)
    assert _cycles(graph) == []
    assert lint_imports(config_filename=config, no_cache=True, no_logo=True) == 0
    (toy_package / "low.py").write_text("X = 1\n\n\ndef f():\n    from .high import X\n")
    assert lint_imports(config_filename=config, no_cache=True, no_logo=True) == 1
    assert "toylayers.low -> toylayers.high" in capsys.readouterr().out
    graph = grimp.build_graph("toylayers", cache_dir=None)
    assert _cycles(graph) == [["toylayers.high", "toylayers.low"]]
