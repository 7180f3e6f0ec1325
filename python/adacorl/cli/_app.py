"""The `adacorl` typer application: the top-level group (one-line errors, see the package
doc), the ``reproduce`` sub-group and the helpers commands share. Every command module
registers on ``app`` (or ``reproduce_app``) from here, and ``adacorl.cli`` imports them all,
so no command module imports the package that imports it."""

from __future__ import annotations

import re
import sys
import time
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


def _no_flag_placeholders(cmd: Any) -> None:
    """A flag takes no value, so its help shows none (typer would print ``<bool>``, which
    reads as if ``--json true`` were accepted): every flag of every command, ``--help``
    included, gets an empty placeholder."""
    for p in getattr(cmd, "params", []):
        if getattr(p, "is_flag", False):
            p.metavar = ""
    if not getattr(cmd, "_adacorl_help_patched", False):
        original = cmd.get_help_option

        def get_help_option(ctx: Any, original=original) -> Any:
            opt = original(ctx)
            if opt is not None:
                opt.metavar = ""
            return opt

        cmd.get_help_option = get_help_option
        cmd._adacorl_help_patched = True
    for sub in getattr(cmd, "commands", {}).values():
        _no_flag_placeholders(sub)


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

    def _as_typed(self, message: str) -> str:
        """An error that starts with a Python argument's name (``data_dir: ...``) names the
        option as the user typed it on the command line (``--data-dir: ...``) when the
        command that ran has that option: one rule for every command."""
        m = re.match(r"([a-z_][a-z0-9_]*):", message)
        if m is None:
            return message
        cmd: Any = self
        for word in getattr(self, "_words", []):
            sub = getattr(cmd, "commands", {}).get(word)
            if sub is None:
                if not word.startswith("-"):
                    break
                continue
            cmd = sub
        for p in getattr(cmd, "params", []):
            longs = [o for o in getattr(p, "opts", ()) if o.startswith("--")]
            if p.name == m.group(1) and getattr(p, "param_type_name", "") == "option" and longs:
                return longs[0] + message[m.end() - 1:]
        return message

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True,
             **extra: Any) -> Any:
        try:  # typer >= 0.2x carries its own copy of click
            from typer._click import exceptions as click_exc
        except ImportError:  # pragma: no cover  (older typer: click itself)
            from click import exceptions as click_exc

        from ..errors import AdacorlError

        self._words = [str(w) for w in (sys.argv[1:] if args is None else args)]
        _no_flag_placeholders(self)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click_exc.NoArgsIsHelpError as exc:  # `adacorl` alone: the help, as usual
            exc.show()
            sys.exit(exc.exit_code)
        except AdacorlError as exc:
            _fail(self._as_typed(str(exc)), 2)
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
    t0, c0 = time.perf_counter(), time.process_time()
    result = run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    result.print()
    # the command's own wall time (loading, fits, episodes, writing; a resumed run's reuse
    # included), and this process's CPU time (worker processes not counted)
    Console().print(f"{wall:.1f} s wall time ({cpu:.1f} s CPU in this process); results "
                    f"written to {out}/ (adacorl report {out})")
