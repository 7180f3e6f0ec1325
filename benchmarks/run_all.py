"""`make bench`: run every benchmarks/bench_*.py in turn (each records its own figures), then
the checks against external references (check_*.py).

The comparisons with external solvers find their sources through the environment (they
say so and skip when unset): ``SARSOP_SRC`` (AdaCompNUS/sarsop's tree, for bench_sarsop.py)
and ``DESPOT_SRC`` (AdaCompNUS/despot's tree with its library built in ``build/``, for
bench_anytime.py and check_laser_tag.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def main() -> int:
    here = Path(__file__).resolve().parent
    scripts = sorted(here.glob("bench_*.py")) + sorted(here.glob("check_*.py"))
    failed = []
    for script in scripts:
        print(f"== {script.name}", flush=True)
        rc = subprocess.call([sys.executable, str(script), *sys.argv[1:]])
        if rc != 0:
            failed.append(script.name)
    if failed:
        print("failed: " + ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
