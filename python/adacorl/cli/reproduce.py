"""``adacorl reproduce ...``: the thesis's tables, ours beside the thesis's figures."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ._app import _report, reproduce_app

SCHEDULER = typer.Option(None, help="Run the jobs on Dask: 'dask' (a local cluster of "
                         "--workers processes) or a scheduler's address, e.g. tcp://host:8786.")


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
    from ..experiments import table_4_4

    _report(lambda: table_4_4.run(
        n_trials, n_train, n_test, seed, out=out, verbose=0 if quiet else 1,
        columns=[c.strip() for c in columns.split(",") if c.strip()] or None,
        n_labelled=n_labelled, max_iter=max_iter, tol=tol, alpha=alpha, rho=rho,
        init=init, n_init=n_init, init_iter=init_iter or None,
        tx_depends_on=tuple(f.strip() for f in tx_depends_on.split(",") if f.strip()),
    ), out)


# --- reproduce table-4.2 / table-4.3 ---------------------------------------------------
def _reproduce_nonparametric(module: str, n_trials: int, truncation: int, max_iter: int | None,
                             tol: float, n_init: int, alpha: float, gamma: float, rho: float,
                             kappa: float, merge_moves: bool, no_switch_bound: float,
                             beta: str | None, p_c: float, p_c_learner: float | None,
                             columns: str, seed: int, out: Path, quiet: bool) -> None:
    import importlib

    mod = importlib.import_module(f"adacorl.experiments.{module}")
    extra = {} if beta is None else {"beta": beta}  # None: the table's own default
    _report(lambda: mod.run(
        n_trials, seed, out=out, verbose=0 if quiet else 1,
        columns=[c.strip() for c in columns.split(",") if c.strip()] or None,
        truncation=truncation, max_iter=max_iter, tol=tol, n_init=n_init, alpha=alpha,
        gamma=gamma, rho=rho, kappa=kappa, merge_moves=merge_moves,
        no_switch_bound=no_switch_bound, p_c=p_c, p_c_learner=p_c_learner, **extra,
    ), out)


_NP_OPTS = dict(
    n_trials=typer.Option(25, help="Trials (the thesis: 25)."),
    truncation=typer.Option(5, help="Truncation K of the iAMM (latent slots)."),
    max_iter=typer.Option(None, help="Cap on the VI iterations of every iAMM column (default: "
                          "none; VI runs until the relative ELBO change is below --tol, as "
                          "the thesis does)."),
    tol=typer.Option(1e-6, help="Relative ELBO change that stops VI (the learner's default)."),
    n_init=typer.Option(1, help="VI restarts (best ELBO kept)."),
    alpha=typer.Option(1.0, help="DP concentration of the T_x / b_x rows."),
    gamma=typer.Option(1.0, help="GEM concentration of beta."),
    rho=typer.Option(1.0, help="Dirichlet prior of policy rows."),
    kappa=typer.Option(0.0, help="Sticky self-transition mass of every T_x row (0: the "
                       "thesis's HDP prior)."),
    merge_moves=typer.Option(False, "--merge-moves/--no-merge-moves",
                             help="Also run the learner's merge moves after VI (the thesis's "
                             "Algorithm 4.1 has none)."),
    no_switch_bound=typer.Option(0.99, help="Global input: T_x(x|x,s,a) >= this on its rows."),
    beta=typer.Option(None, help="Stick weights of every iAMM column: 'learned' (the point "
                      "estimate beta* of Algorithm 4.1; Table 4.2's default), 'prior-mean' "
                      "(held at the GEM mean; Table 4.3's default) or 'uniform' (held at "
                      "1/(K+1), as pyhsmm's batch mean-field; see docs/nonparametric.md)."),
    p_c=typer.Option(0.9, help="How often a change-point indicator of the Semi-Sup columns is "
                     "right (the thesis: 0.9); in (0.5, 1]."),
    p_c_learner=typer.Option(None, help="The change-points' confidence the learner is told "
                             "(Eq. 4.30; default: --p-c, as the thesis); in (0.5, 1]."),
    columns=typer.Option("", help="Comma-separated column names (default: all five)."),
    seed=typer.Option(0, help="Master seed; the same seed gives the same table."),
    quiet=typer.Option(False, "--quiet", help="No progress bar."),
)


def _nonparametric_command(name: str, module: str, doc: str):
    """Register ``adacorl reproduce <name>`` running :mod:`adacorl.experiments.<module>`
    (Tables 4.2 and 4.3 take the same options; only the default output folder differs).
    VI runs until its ELBO converges (``--tol``) unless ``--max-iter`` caps it."""

    def command(
        n_trials: int = _NP_OPTS["n_trials"], truncation: int = _NP_OPTS["truncation"],
        max_iter: Optional[int] = _NP_OPTS["max_iter"], tol: float = _NP_OPTS["tol"],
        n_init: int = _NP_OPTS["n_init"], alpha: float = _NP_OPTS["alpha"],
        gamma: float = _NP_OPTS["gamma"], rho: float = _NP_OPTS["rho"],
        kappa: float = _NP_OPTS["kappa"], merge_moves: bool = _NP_OPTS["merge_moves"],
        no_switch_bound: float = _NP_OPTS["no_switch_bound"],
        beta: Optional[str] = _NP_OPTS["beta"], p_c: float = _NP_OPTS["p_c"],
        p_c_learner: Optional[float] = _NP_OPTS["p_c_learner"],
        columns: str = _NP_OPTS["columns"], seed: int = _NP_OPTS["seed"],
        out: Path = typer.Option(Path(f"results/{name}"), help="Output folder (JSON + CSV)."),
        quiet: bool = _NP_OPTS["quiet"],
    ) -> None:
        _reproduce_nonparametric(module, n_trials, truncation, max_iter, tol, n_init, alpha,
                                 gamma, rho, kappa, merge_moves, no_switch_bound, beta, p_c,
                                 p_c_learner, columns, seed, out, quiet)

    command.__name__ = command.__qualname__ = f"reproduce_{module}"
    command.__doc__ = doc
    return reproduce_app.command(name)(command)


reproduce_table_4_2 = _nonparametric_command(
    "table-4.2", "table_4_2",
    "Thesis Table 4.2: MaxEnt IRL and iAMM learning (Unsup / Semi-Sup / Hybrid) in Line World; "
    "VI until the ELBO converges (--tol) unless --max-iter caps it.")
reproduce_table_4_3 = _nonparametric_command(
    "table-4.3", "table_4_3",
    "Thesis Table 4.3: MaxEnt IRL and iAMM learning (Unsup / Semi-Sup / Hybrid) on the Highway "
    "(200 states, traces of 40 steps); VI until the ELBO converges (--tol) unless --max-iter "
    "caps it.")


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
        workers: int = typer.Option(0, help="Worker processes for fits and episodes (0: every "
                                    "core)."),
        scheduler: str = SCHEDULER,
        seed: int = typer.Option(0, help="Master seed."),
        out: Path = typer.Option(Path(f"results/{name}"), help="Run folder (resumed if present)."),
        quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    ) -> None:
        import importlib

        from ..experiments._parallel import check_scheduler
        from ..experiments.closed_loop import Config

        config = Config(domain=domain, size=size, n_models=models, episodes=episodes,
                        budget=budget or None, max_trials=max_trials or None, K=K,
                        approaches=tuple(a.strip() for a in approaches.split(",") if a.strip()),
                        workers=workers, seed=seed)
        mod = importlib.import_module(f"adacorl.experiments.{module}")
        check_scheduler(scheduler)
        _report(lambda: mod.run(config, out=out, verbose=0 if quiet else 1,
                                scheduler=scheduler), out)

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
    scheduler: str = SCHEDULER,
    seed: int = typer.Option(0, help="Master seed (participants, worlds, planners)."),
    out: Path = typer.Option(Path("results/table-6.1"), help="Run folder (resumed if present)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Thesis Table 6.1: Silent / Hand-crafted / POMDP-based communication.

    With simulated participants (the thesis's figures are from human participants)."""
    from ..experiments import table_6_1
    from ..experiments._parallel import check_scheduler

    check_scheduler(scheduler)
    config = table_6_1.Config(participants=participants, repetitions=repetitions,
                              budget=budget or None, max_trials=max_trials or None, K=K,
                              workers=workers, seed=seed)
    _report(lambda: table_6_1.run(config, out=out, verbose=0 if quiet else 1,
                                  scheduler=scheduler), out)




def _numbers(name: str, text: str) -> tuple:
    """A comma-separated list of numbers from the command line, or a one-line error."""
    from ..errors import InvalidConfigError

    out = []
    for part in text.split(","):
        try:
            out.append(float(part))
        except ValueError:
            raise InvalidConfigError(f"--{name}: expected comma-separated numbers, got "
                                     f"{text!r}") from None
    return tuple(out)


@reproduce_app.command("comm-map")
def reproduce_comm_map(
    compliance: str = typer.Option("0.3,0.6,0.95", help="Participant compliance values."),
    plausible: str = typer.Option("1,2,4", help="Plausible next intents at the pantry (1-4)."),
    rho_a: str = typer.Option("0.1,1,5", help="Message cost rho_a values (rho_b = 15 rho_a)."),
    episodes: int = typer.Option(8, help="Paired episodes per cell and robot."),
    max_trials: int = typer.Option(200, help="R-DESPOT trials a decision."),
    K: int = typer.Option(200, "--K", help="R-DESPOT scenarios."),
    workers: int = typer.Option(0, help="Cell processes (0: every core)."),
    scheduler: str = SCHEDULER,
    seed: int = typer.Option(0, help="Master seed (participants, worlds, planners)."),
    out: Path = typer.Option(Path("results/comm-map"), help="Run folder (resumed if present)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """When does talking pay: the POMDP robot's advantage over Silent and Hand-crafted on a
    grid of compliance, intent uncertainty and message cost, with heat maps."""
    from ..experiments import comm_map
    from ..experiments._parallel import check_scheduler

    check_scheduler(scheduler)
    config = comm_map.Config(compliance=_numbers("compliance", compliance),
                             plausible=_numbers("plausible", plausible),
                             rho_a=_numbers("rho-a", rho_a), episodes=episodes,
                             max_trials=max_trials, K=K, workers=workers, seed=seed)
    _report(lambda: comm_map.run(config, out=out, verbose=0 if quiet else 1,
                                 scheduler=scheduler), out)


@reproduce_app.command("all")
def reproduce_all(
    out: Path = typer.Option(Path("results"), help="Parent folder: one run folder per table."),
    workers: int = typer.Option(0, help="Worker processes (0: every core)."),
    scheduler: str = SCHEDULER,
    quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
) -> None:
    """Every table of the thesis at its settings, one after the other.

    Tables 4.2-4.4, 5.1, 5.2 and 6.1 (hours on two cores); each resumes where an earlier
    run stopped."""
    from rich.console import Console

    from .._io import check_output_dir
    from ..experiments import table_4_2, table_4_3, table_4_4, table_5_1, table_5_2, table_6_1
    from ..experiments._parallel import check_scheduler
    from ..experiments.closed_loop import Config

    check_scheduler(scheduler)
    names = ("table-4.4", "table-4.2", "table-4.3", "table-5.1", "table-5.2", "table-6.1")
    for name in names:
        check_output_dir(out / name, "out")
    v = 0 if quiet else 1
    runs = {
        "table-4.4": lambda o: table_4_4.run(10, 16, 16, 0, out=o, verbose=v),
        "table-4.2": lambda o: table_4_2.run(25, 0, out=o, verbose=v),
        "table-4.3": lambda o: table_4_3.run(25, 0, out=o, verbose=v),
        "table-5.1": lambda o: table_5_1.run(Config(domain="shared_workspace", workers=workers),
                                             o, v, scheduler=scheduler),
        "table-5.2": lambda o: table_5_2.run(Config(domain="handover", workers=workers), o, v,
                                             scheduler=scheduler),
        "table-6.1": lambda o: table_6_1.run(table_6_1.Config(workers=workers), o, v,
                                             scheduler=scheduler),
    }
    console = Console()
    for name in names:
        console.rule(name)
        result = runs[name](out / name)
        result.print()
        console.print(f"{result.seconds:.1f} s; results written to {out / name}/")
