"""Install adacorl's dependencies for the given extras at the versions of constraints.txt.

Usage: python tools/install_deps.py [EXTRA ...]   (e.g. ``test``, ``bench``)

pyproject.toml declares compatible ranges (what a user installs adacorl against); the
constraints file pins the exact versions our make targets use, so every run is the same.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Installed without their own dependencies: overcooked-ai's simulator and data need only
# numpy (and pandas, which the extra names); its Gym / pygame / IPython front end is unused.
NO_DEPS = {"overcooked-ai"}


def _name(req: str) -> str:
    return re.split(r"[<>=!~\[; ]", req, maxsplit=1)[0].strip().lower()


def main(extras: list[str]) -> int:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    optional = project.get("optional-dependencies", {})
    unknown = [e for e in extras if e not in optional]
    if unknown:
        print(f"install_deps: unknown extra(s) {unknown}; known: {sorted(optional)}",
              file=sys.stderr)
        return 2
    reqs = list(project["dependencies"])
    for e in extras:
        reqs += optional[e]
    plain = [r for r in reqs if _name(r) not in NO_DEPS]
    bare = [r for r in reqs if _name(r) in NO_DEPS]
    base = [sys.executable, "-m", "pip", "install", "--quiet", "-c",
            str(ROOT / "constraints.txt")]
    rc = subprocess.call(base + plain)
    if rc == 0 and bare:
        rc = subprocess.call(base + ["--no-deps", *bare])
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
