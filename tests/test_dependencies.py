"""The package declares compatible ranges; constraints.txt pins one version inside each."""

from __future__ import annotations

import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not pinned with =="
            pins[canonicalize_name(name)] = version
    return pins


def _requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        reqs += extra
    return [Requirement(r) for r in reqs]


def test_requirements_are_ranges_not_pins():
    for req in _requirements():
        assert not any(s.operator == "==" for s in req.specifier), \
            f"pyproject.toml: {req} pins a version; declare a compatible range"
        assert req.specifier, f"pyproject.toml: {req} declares no range at all"


def test_every_requirement_is_pinned_inside_its_range():
    pins = _pins()
    for req in _requirements():
        name = canonicalize_name(req.name)
        assert name in pins, f"constraints.txt: no pin for {req.name}"
        assert req.specifier.contains(pins[name]), \
            f"constraints.txt: {req.name}=={pins[name]} is outside {req}"
