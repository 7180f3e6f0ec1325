"""The `adacorl` typer application: the top-level group (one-line errors, see the package
doc), the ``reproduce`` sub-group and the helpers commands share. Every command module
registers on ``app`` (or ``reproduce_app``) from here, and ``adacorl.cli`` imports them all,
so no command module imports the package that imports it."""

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


# Commands whose run folder keeps what finished, so that the same command resumes.
_RESUMABLE = ("learn", "simulate", "reproduce", "evaluate")


class _Cli(TyperGroup):
    """The top-level group: turns errors into one line on stderr (module doc)."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            words = getattr(self, "_words", [])
            again = (" run the same command again to resume: what finished is kept in its "
                     "run folder") if words and words[0] in _RESUMABLE else ""
            print(f"interrupted (Ctrl-C);{again}" if again else "interrupted (Ctrl-C)",
                  file=sys.stderr, flush=True)
            sys.exit(130)

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True,
             **extra: Any) -> Any:
        try:  # typer >= 0.2x carries its own copy of click
            from typer._click import exceptions as click_exc
        except ImportError:  # pragma: no cover  (older typer: click itself)
            from click import exceptions as click_exc

        from ..errors import AdacorlError

        self._words = [str(w) for w in (sys.argv[1:] if args is None else args)]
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
        except RecursionError:
            _fail("the input is nested too deeply to be read", 2)
        except MemoryError:
            _fail("the input is too large to be held in memory", 2)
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
def demo(out: Path = typer.Option(Path("runs/demo"), "--out", "-o",
                                  help="Run folder (its report: OUT/report.html).")) -> None:
    """Run adacorl's most complete pipeline on its built-in default data.

    Writes a run folder with its report (about 30 s on two cores)."""
    from ..demo import run_demo

    run_demo(out)


class options_as_typed:
    """``with options_as_typed(data_dir="--data-dir"): ...``: an adacorl error whose message
    starts with a Python argument's name (``data_dir: ...``) names the option as the user
    typed it on the command line (``--data-dir: ...``), same class."""

    def __init__(self, **names: str):
        self.names = names

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind, exc, tb) -> bool:
        from ..errors import AdacorlError

        if isinstance(exc, AdacorlError):
            msg = str(exc)
            for name, option in self.names.items():
                if msg.startswith(f"{name}:"):
                    raise type(exc)(option + msg[len(name):]) from None
        return False


def _report(run, out: Path) -> None:
    """Check ``out`` (before any work), call ``run()`` (an experiment), print its table and
    where it wrote. Errors are reported by the group (module doc)."""
    from rich.console import Console

    from .._io import check_output_dir

    check_output_dir(out, "out")
    result = run()
    result.print()
    Console().print(f"{result.seconds:.1f} s; results written to {out}/")
