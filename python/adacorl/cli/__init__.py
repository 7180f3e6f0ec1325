"""The `adacorl` command line (typer): ``demo``, ``learn``, ``simulate``, ``plan``,
``report``, ``export-pomdp``, ``reproduce ...`` (one module per family of commands).

Every command checks its options and its output folder before any work. A bad option or
input (an :class:`~adacorl.errors.AdacorlError`, or an option typer cannot parse) is one
line on stderr, ``error: <message naming the option and the value>``, and exit status 2;
an operating-system error (a full disk, say) is one line and exit status 1; Ctrl-C exits
with 130. No traceback is shown for any of them.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Sequence

import typer
from typer.core import TyperGroup


def _fail(message: str, code: int) -> None:
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr, flush=True)
    sys.exit(code)


def _given(exc: Exception, args: Sequence[str] | None) -> str:
    """The words ``(got 'VALUE')`` for an option typer refused: the message shows the value."""
    param = getattr(exc, "param", None)
    opts = list(getattr(param, "opts", None) or ()) + list(
        getattr(param, "secondary_opts", None) or ())
    words = list(sys.argv[1:] if args is None else args)
    for i, word in enumerate(words):
        for opt in opts:
            if word == opt and i + 1 < len(words):
                return f" (got {words[i + 1]!r})"
            if word.startswith(opt + "="):
                return f" (got {word[len(opt) + 1:]!r})"
    return ""


class _Cli(TyperGroup):
    """The top-level group: turns errors into one line on stderr (module doc)."""

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True,
             **extra: Any) -> Any:
        try:  # typer >= 0.2x carries its own copy of click
            from typer._click import exceptions as click_exc
        except ImportError:  # pragma: no cover  (older typer: click itself)
            from click import exceptions as click_exc

        from ..errors import AdacorlError

        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click_exc.NoArgsIsHelpError as exc:  # `adacorl` alone: the help, as usual
            exc.show()
            sys.exit(exc.exit_code)
        except AdacorlError as exc:
            _fail(str(exc), 2)
        except click_exc.ClickException as exc:  # options typer could not parse
            _fail(exc.format_message() + _given(exc, args),
                  2 if isinstance(exc, click_exc.UsageError) else exc.exit_code)
        except typer.Abort:
            _fail("aborted", 1)
        except OSError as exc:
            _fail(str(exc), 1)
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)


app = typer.Typer(cls=_Cli, add_completion=False, no_args_is_help=True,
                  help="adacorl: learn, plan, evaluate.")
reproduce_app = typer.Typer(no_args_is_help=True, help="Reproduce a table of the thesis.")
app.add_typer(reproduce_app, name="reproduce")


def _version(value: bool) -> None:
    if value:
        from .. import __version__

        print(f"adacorl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """adacorl: learn, plan, evaluate."""


@app.command()
def demo() -> None:
    """Run adacorl's most complete pipeline on its built-in default data."""
    from ..demo import run_demo

    run_demo()


def _report(run, out: Path) -> None:
    """Check ``out`` (before any work), call ``run()`` (an experiment), print its table and
    where it wrote. Errors are reported by the group (module doc)."""
    from rich.console import Console

    from .._io import check_output_dir

    check_output_dir(out, "out")
    result = run()
    result.print()
    Console().print(f"{result.seconds:.1f} s; results written to {out}/")


from . import evaluate as _evaluate  # noqa: E402,F401  (registers the commands)
from . import export as _export  # noqa: E402,F401
from . import learn as _learn  # noqa: E402,F401
from . import reproduce as _reproduce  # noqa: E402,F401
from . import simulate as _simulate  # noqa: E402,F401

def main() -> None:  # entry point of the `adacorl` script
    app()


if __name__ == "__main__":
    main()
