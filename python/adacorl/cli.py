"""The `adacorl` command line (typer).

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

        from .errors import AdacorlError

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
        from . import __version__

        print(f"adacorl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """adacorl: learn, plan, evaluate."""


@app.command()
def demo() -> None:
    """Run adacorl's most complete pipeline on its built-in default data."""
    from .demo import run_demo

    run_demo()


def _report(run, out: Path) -> None:
    """Check ``out`` (before any work), call ``run()`` (an experiment), print its table and
    where it wrote. Errors are reported by the group (module doc)."""
    from rich.console import Console

    from ._io import check_output_dir

    check_output_dir(out, "out")
    result = run()
    result.print()
    Console().print(f"{result.seconds:.1f} s; results written to {out}/")


# --- reproduce table-4.4 (h/sandwich) ---------------------------------------------------
@reproduce_app.command("table-4.4")
def reproduce_table_4_4(
    n_trials: int = typer.Option(10, help="Trials (the thesis: 10)."),
    n_train: int = typer.Option(16, help="Training traces per trial."),
    n_test: int = typer.Option(16, help="Test traces per trial."),
    n_labelled: int = typer.Option(4, help="Labelled training traces for Semi-Sup."),
    max_iter: int = typer.Option(300, help="VI iterations at most (every column)."),
    tol: float = typer.Option(1e-6, help="Relative ELBO change that stops VI."),
    alpha: float = typer.Option(1.0, help="Dirichlet prior of b_x and T_x rows."),
    rho: float = typer.Option(1.0, help="Dirichlet prior of policy rows."),
    tx_depends_on: str = typer.Option("x,s", help="Factors T_x depends on (PS4), e.g. x,s,a."),
    init: str = typer.Option("kmeans", help="VI initialisation: kmeans, random or gibbs."),
    n_init: int = typer.Option(1, help="VI restarts (best ELBO kept)."),
    init_iter: int = typer.Option(0, help="Iterations of each restart before only the best "
                                  "goes on (0: every restart runs to the end)."),
    columns: str = typer.Option("", help="Comma-separated column names (default: all)."),
    seed: int = typer.Option(0, help="Master seed; the same seed gives the same table."),
    out: Path = typer.Option(Path("results/table-4.4"), help="Output folder (JSON + CSV)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Thesis Table 4.4: Sup / Unsup / Semi-Sup AMM learning on the sandwich task."""
    from .experiments import table_4_4

    _report(lambda: table_4_4.run(
        n_trials, n_train, n_test, seed, out=out, verbose=0 if quiet else 1,
        columns=[c.strip() for c in columns.split(",") if c.strip()] or None,
        n_labelled=n_labelled, max_iter=max_iter, tol=tol, alpha=alpha, rho=rho,
        init=init, n_init=n_init, init_iter=init_iter or None,
        tx_depends_on=tuple(f.strip() for f in tx_depends_on.split(",") if f.strip()),
    ), out)


# --- reproduce table-4.2 / table-4.3 ---------------------------------------------------
def _reproduce_nonparametric(module: str, n_trials: int, truncation: int, max_iter: int,
                             tol: float, n_init: int, alpha: float, gamma: float, rho: float,
                             no_switch_bound: float, columns: str, seed: int, out: Path,
                             quiet: bool) -> None:
    import importlib

    mod = importlib.import_module(f".experiments.{module}", __package__)
    _report(lambda: mod.run(
        n_trials, seed, out=out, verbose=0 if quiet else 1,
        columns=[c.strip() for c in columns.split(",") if c.strip()] or None,
        truncation=truncation, max_iter=max_iter, tol=tol, n_init=n_init, alpha=alpha,
        gamma=gamma, rho=rho, no_switch_bound=no_switch_bound,
    ), out)


_NP_OPTS = dict(
    n_trials=typer.Option(25, help="Trials (the thesis: 25)."),
    truncation=typer.Option(5, help="Truncation K of the iAMM (latent slots)."),
    max_iter=typer.Option(50, help="VI iterations at most (every iAMM column)."),
    tol=typer.Option(1e-5, help="Relative ELBO change that stops VI."),
    n_init=typer.Option(1, help="VI restarts (best ELBO kept)."),
    alpha=typer.Option(1.0, help="DP concentration of the T_x / b_x rows."),
    gamma=typer.Option(1.0, help="GEM concentration of beta."),
    rho=typer.Option(1.0, help="Dirichlet prior of policy rows."),
    no_switch_bound=typer.Option(0.99, help="Global input: T_x(x|x,s,a) >= this on its rows."),
    columns=typer.Option("", help="Comma-separated column names (default: all five)."),
    seed=typer.Option(0, help="Master seed; the same seed gives the same table."),
    quiet=typer.Option(False, "--quiet", help="No progress bar."),
)


def _nonparametric_command(name: str, module: str, doc: str):
    """Register ``adacorl reproduce <name>`` running :mod:`adacorl.experiments.<module>`
    (Tables 4.2 and 4.3 take the same options; only the default output folder differs)."""

    def command(
        n_trials: int = _NP_OPTS["n_trials"], truncation: int = _NP_OPTS["truncation"],
        max_iter: int = _NP_OPTS["max_iter"], tol: float = _NP_OPTS["tol"],
        n_init: int = _NP_OPTS["n_init"], alpha: float = _NP_OPTS["alpha"],
        gamma: float = _NP_OPTS["gamma"], rho: float = _NP_OPTS["rho"],
        no_switch_bound: float = _NP_OPTS["no_switch_bound"], columns: str = _NP_OPTS["columns"],
        seed: int = _NP_OPTS["seed"],
        out: Path = typer.Option(Path(f"results/{name}"), help="Output folder (JSON + CSV)."),
        quiet: bool = _NP_OPTS["quiet"],
    ) -> None:
        _reproduce_nonparametric(module, n_trials, truncation, max_iter, tol, n_init, alpha,
                                 gamma, rho, no_switch_bound, columns, seed, out, quiet)

    command.__name__ = command.__qualname__ = f"reproduce_{module}"
    command.__doc__ = doc
    return reproduce_app.command(name)(command)


reproduce_table_4_2 = _nonparametric_command(
    "table-4.2", "table_4_2",
    "Thesis Table 4.2: MaxEnt IRL and iAMM learning (Unsup / Semi-Sup / Hybrid) in Line World.")
reproduce_table_4_3 = _nonparametric_command(
    "table-4.3", "table_4_3",
    "Thesis Table 4.3: MaxEnt IRL and iAMM learning (Unsup / Semi-Sup / Hybrid) on the Highway.")


# --- reproduce table-5.1 / table-5.2 ---------------------------------------------------
def _closed_loop_command(name: str, module: str, domain: str, doc: str):
    """Register ``adacorl reproduce <name>`` (Tables 5.1 and 5.2 share their options)."""

    def command(
        size: str = typer.Option("full", help="Task size: full (the thesis's) or small."),
        models: int = typer.Option(10, help="Models learned per approach (best test error kept)."),
        episodes: int = typer.Option(32, help="Closed-loop episodes per approach."),
        budget: float = typer.Option(0.3, help="Seconds a decision (0: use --max-trials)."),
        max_trials: int = typer.Option(0, help="Trials a decision (0: no cap); with --budget 0 "
                                       "the table does not depend on the machine."),
        K: int = typer.Option(500, "--K", help="R-DESPOT scenarios."),
        approaches: str = typer.Option(",".join(_APPROACHES), help="Comma-separated approaches."),
        workers: int = typer.Option(0, help="Episode processes (0: every core)."),
        seed: int = typer.Option(0, help="Master seed."),
        out: Path = typer.Option(Path(f"results/{name}"), help="Run folder (resumed if present)."),
        quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    ) -> None:
        import importlib

        from .experiments.closed_loop import Config

        config = Config(domain=domain, size=size, n_models=models, episodes=episodes,
                        budget=budget or None, max_trials=max_trials or None, K=K,
                        approaches=tuple(a.strip() for a in approaches.split(",") if a.strip()),
                        workers=workers, seed=seed)
        mod = importlib.import_module(f".experiments.{module}", __package__)
        _report(lambda: mod.run(config, out=out, verbose=0 if quiet else 1), out)

    command.__name__ = command.__qualname__ = f"reproduce_{module}"
    command.__doc__ = doc
    return reproduce_app.command(name)(command)


_APPROACHES = ("Hand-crafted", "Supervised", "Hybrid-A", "Hybrid-B")
reproduce_table_5_1 = _closed_loop_command(
    "table-5.1", "table_5_1", "shared_workspace",
    "Thesis Table 5.1: human models (hand-crafted, supervised, hybrid) in closed loop, "
    "shared workspace.")
reproduce_table_5_2 = _closed_loop_command(
    "table-5.2", "table_5_2", "handover",
    "Thesis Table 5.2: human models (hand-crafted, supervised, hybrid) in closed loop, "
    "handover task.")


@reproduce_app.command("table-6.1")
def reproduce_table_6_1(
    participants: int = typer.Option(15, help="Simulated participants (the thesis: 15 people)."),
    repetitions: int = typer.Option(2, help="Repetitions of each condition per participant."),
    budget: float = typer.Option(0.3, help="Seconds a decision (0: use --max-trials)."),
    max_trials: int = typer.Option(0, help="Trials a decision (0: no cap)."),
    K: int = typer.Option(500, "--K", help="R-DESPOT scenarios."),
    workers: int = typer.Option(0, help="Episode processes (0: every core)."),
    seed: int = typer.Option(0, help="Master seed (participants, worlds, planners)."),
    out: Path = typer.Option(Path("results/table-6.1"), help="Run folder (resumed if present)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Thesis Table 6.1: Silent / Hand-crafted / POMDP-based communication with simulated
    participants (the thesis's figures are from human participants)."""
    from .experiments import table_6_1

    config = table_6_1.Config(participants=participants, repetitions=repetitions,
                              budget=budget or None, max_trials=max_trials or None, K=K,
                              workers=workers, seed=seed)
    _report(lambda: table_6_1.run(config, out=out, verbose=0 if quiet else 1), out)


def main() -> None:  # entry point of the `adacorl` script
    app()


if __name__ == "__main__":
    main()
