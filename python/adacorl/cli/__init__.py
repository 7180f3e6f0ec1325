"""The `adacorl` command line (typer): ``demo``, ``learn``, ``simulate``, ``plan``,
``report``, ``export-pomdp``, ``reproduce ...`` (one module per family of commands).

Every command checks its options and its output folder before any work. A bad option or
input (an :class:`~adacorl.errors.AdacorlError`, or an option typer cannot parse) is one
line on stderr, ``error: <message naming the option and the value>``, and exit status 2;
an operating-system error (a full disk, say) is one line and exit status 1; Ctrl-C exits
with 130, saying that a rerun of the same command resumes (for the commands with a run
folder). An input nested too deeply for Python (``RecursionError``) or too large for memory
(``MemoryError``) that a check missed is one line and exit status 2 as well. No traceback
is shown for any of them.
"""

from __future__ import annotations

from ._app import _report, app, reproduce_app
from . import active as _active  # noqa: F401  (registers the commands)
from . import evaluate as _evaluate  # noqa: F401
from . import export as _export  # noqa: F401
from . import learn as _learn  # noqa: F401
from . import partner as _partner  # noqa: F401
from . import reproduce as _reproduce  # noqa: F401
from . import simulate as _simulate  # noqa: F401
from . import study as _study  # noqa: F401

__all__ = ["app", "main", "reproduce_app"]


def main() -> None:  # entry point of the `adacorl` script
    app()


if __name__ == "__main__":
    main()
