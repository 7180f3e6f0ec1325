"""``adacorl suggest-labels``, ``adacorl suggest-specs`` and ``adacorl reproduce
active-learning`` (docs/active_learning.md)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ._app import app, reproduce_app

_TRACES = typer.Argument(..., help="Traces: a Parquet or CSV file (columns trace,s,a[,x]).")
_LATENT = typer.Option(..., "--latent", "-K", help="Latent states K of the AMM.")


def _opts(traces, latent, specs, labels, task, tx_depends_on, max_iter, tol, seed):
    from ..workflows.active import FitOptions

    return FitOptions(traces=str(traces), latent=latent,
                      specs=None if specs is None else str(specs), labels=labels, task=task,
                      tx_depends_on=tuple(f.strip() for f in tx_depends_on.split(",")
                                          if f.strip()),
                      max_iter=max_iter, tol=tol, seed=seed)


@app.command("suggest-labels")
def suggest_labels(
    traces: Path = _TRACES,
    latent: int = _LATENT,
    budget: int = typer.Option(1, help="How many traces or segments to suggest."),
    unit: str = typer.Option("trace", help="What to label: trace or segment."),
    acquisition: str = typer.Option("entropy", help="entropy, eig, density or random."),
    segment_length: int = typer.Option(10, help="Steps of a segment (unit=segment)."),
    n_samples: int = typer.Option(64, help="Posterior draws of the eig acquisition."),
    diversity: float = typer.Option(0.5, help="Redundancy discount of a batch, in [0, 1]."),
    specs: Path = typer.Option(None, help="High-level inputs (a PS1-PS4 spec file)."),
    labels: str = typer.Option("all", help="Traces whose labels are kept: all, none, 0,2-4."),
    task: str = typer.Option(None, help="A task file or built-in task giving T_s."),
    tx_depends_on: str = typer.Option("x,s,a", help="Factors T_x depends on (PS4)."),
    max_iter: int = typer.Option(300, help="VI iterations at most."),
    tol: float = typer.Option(1e-6, help="Relative ELBO change that stops VI."),
    seed: int = typer.Option(0, help="Seed of the fit and of the suggestion."),
    out: Path = typer.Option(None, "--out", "-o", help="Also write the suggestion as JSON."),
    as_json: bool = typer.Option(False, "--json", help="Print the suggestion as JSON."),
) -> None:
    """Which traces or segments to label next (active learning, thesis Sec. 4.10)."""
    from rich.console import Console
    from rich.table import Table

    from .._io import atomic_write_json, check_output_file
    from ..workflows.active import suggest_labels as run

    if out is not None:
        check_output_file(out, "out")
    res = run(_opts(traces, latent, specs, labels, task, tx_depends_on, max_iter, tol, seed),
              budget=budget, unit=unit, acquisition=acquisition,
              segment_length=segment_length, n_samples=n_samples, diversity=diversity,
              seed=seed)
    if out is not None:
        atomic_write_json(out, res)
    if as_json:
        print(json.dumps(res, indent=2))
        return
    t = Table(title=f"label next ({acquisition}, {unit}s)")
    for col in ("rank", "trace", "first step", "last step", "score"):
        t.add_column(col, justify="right")
    for r in res["picked"]:
        t.add_row(str(r["rank"]), str(r["trace"]), str(r["first_step"]), str(r["last_step"]),
                  f"{r['score']:.4g}")
    Console().print(t)


@app.command("suggest-specs")
def suggest_specs(
    traces: Path = _TRACES,
    latent: int = _LATENT,
    specs: Path = typer.Option(None, help="The spec file: read (its statements hold in the "
                               "fit) and written (the accepted statements are appended)."),
    top: int = typer.Option(10, help="Candidates shown."),
    accept: str = typer.Option("none", help="Ranks to accept without asking: none, all, 1,3."),
    interactive: bool = typer.Option(False, "--interactive", "-i",
                                     help="Ask about each candidate in turn."),
    eps: float = typer.Option(1e-3, help="The bound of a PS1 statement (theta <= eps)."),
    labels: str = typer.Option("all", help="Traces whose labels are kept: all, none, 0,2-4."),
    task: str = typer.Option(None, help="A task file or built-in task giving T_s."),
    tx_depends_on: str = typer.Option("x,s,a", help="Factors T_x depends on (PS4)."),
    max_iter: int = typer.Option(300, help="VI iterations at most."),
    tol: float = typer.Option(1e-6, help="Relative ELBO change that stops VI."),
    seed: int = typer.Option(0, help="Seed of the fit."),
    as_json: bool = typer.Option(False, "--json", help="Print the candidates as JSON."),
) -> None:
    """PS1 / PS3 statements the fit supports or contradicts, ranked by how much confirming
    each would change it; accepted ones go into the spec file."""
    from rich.console import Console
    from rich.table import Table

    from ..errors import InvalidConfigError
    from ..workflows.active import accept_specs, parse_picks
    from ..workflows.active import suggest_specs as run

    if (accept != "none" or interactive) and specs is None:
        raise InvalidConfigError("specs: give the spec file (--specs FILE) the accepted "
                                 "statements are written into")
    cands = run(_opts(traces, latent, specs, labels, task, tx_depends_on, max_iter, tol, seed),
                top=top, eps=eps)
    picks = parse_picks(accept, len(cands)) if cands else []
    if as_json:
        print(json.dumps([c.to_dict() for c in cands], indent=2))
    else:
        t = Table(title="statements to confirm (largest change of the fit first)")
        for col in ("rank", "statement", "the data", "evidence (nats)", "change",
                    "posterior mean", "expected count"):
            t.add_column(col, justify="left" if col == "statement" else "right")
        for k, c in enumerate(cands):
            t.add_row(str(k + 1), c.text, c.status, f"{c.evidence:.1f}", f"{c.change:.4g}",
                      f"{c.mean:.3f}", f"{c.expected_count:.1f}")
        Console().print(t)
    if interactive:
        picks = [k for k, c in enumerate(cands)
                 if typer.confirm(f"{k + 1}. {c.text} ({c.status}, change {c.change:.3g}): "
                                  "accept?", default=False)]
    if picks:
        path = accept_specs(specs, cands, picks)
        Console(stderr=as_json).print(f"{len(picks)} statement(s) written into {path}")


@reproduce_app.command("active-learning")
def reproduce_active_learning(
    seeds: int = typer.Option(10, help="Seeds per curve (>= 10 for the issue's figures)."),
    domains: str = typer.Option("sandwich,highway,overcooked", help="Domains, comma-separated."),
    units: str = typer.Option("trace,segment", help="Units: trace, segment."),
    acquisitions: str = typer.Option("random,entropy,eig,density", help="Acquisitions."),
    n_train: int = typer.Option(10, help="Training traces per domain (the pool; Overcooked's "
                                "cramped_room has 16)."),
    rounds: int = typer.Option(8, help="Labelling rounds after the first fit (8: up to 9 of the "
                               "10 training traces)."),
    max_iter: int = typer.Option(100, help="VI iterations at most per fit."),
    workers: int = typer.Option(1, help="Worker processes (or Dask workers)."),
    scheduler: str = typer.Option(None, help="Run the jobs on Dask: 'dask' (a local cluster "
                                  "of --workers processes) or a scheduler's address."),
    seed: int = typer.Option(0, help="Master seed."),
    out: Path = typer.Option(Path("results/active-learning"), help="Run folder (resumed if "
                             "present)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Labelling curves of active hybrid learning: each acquisition against random."""
    from rich.console import Console

    from .._io import check_output_dir
    from ..experiments import active_learning as al

    split = lambda s: tuple(p.strip() for p in s.split(",") if p.strip())  # noqa: E731
    config = al.Config(domains=split(domains), units=split(units),
                       acquisitions=split(acquisitions), n_seeds=seeds, rounds=rounds,
                       n_train=tuple((d, n_train) for d in al.DOMAINS),
                       max_iter=max_iter, seed=seed)
    check_output_dir(out, "out")
    res = al.run(config, out, workers=workers, scheduler=scheduler, verbose=0 if quiet else 1)
    al.print_summary(res)
    Console().print(f"job time {res['job_seconds']:.0f} s (CPU {res['job_cpu_seconds']:.0f} s); "
                    f"results written to {out}/")
