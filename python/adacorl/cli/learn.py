"""``adacorl learn TRACES --latent K``: an AMM from the user's traces, in a run folder."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from ._app import app


@app.command()
def learn(
    traces: Path = typer.Argument(..., help="Traces: a Parquet file or a CSV file "
                                  "(columns trace,s,a[,x][,c], one row per step)."),
    latent: int = typer.Option(..., "--latent", "-K", help="Latent states K of the AMM."),
    specs: Path = typer.Option(None, help="High-level inputs, a YAML or JSON file of PS1-PS4 "
                               "specs and constraints (docs/guide.md)."),
    labels: str = typer.Option("all", help="Traces whose labels are kept: all, none, or "
                               "indices and ranges such as 0,1,5-7."),
    task: str = typer.Option(None, help="A task file or built-in task giving T_s and the "
                             "sizes (default: sizes from the traces, T_s not needed)."),
    tx_depends_on: str = typer.Option("x,s,a", help="Factors T_x depends on (PS4)."),
    init: str = typer.Option("kmeans", help="Initialisation: kmeans, random or gibbs."),
    n_init: int = typer.Option(1, help="Restarts (best ELBO kept)."),
    max_iter: int = typer.Option(300, help="VI iterations at most."),
    tol: float = typer.Option(1e-6, help="Relative ELBO change that stops VI."),
    seed: int = typer.Option(0, help="Seed of the initialisation."),
    out: Path = typer.Option(Path("runs/learn"), "--out", "-o",
                             help="Run folder (resumed if present); the model is "
                                  "OUT/model.npz. A path ending in .npz writes the model "
                                  "there, with its run folder beside it (OUT without .npz)."),
    as_json: bool = typer.Option(False, "--json", help="Print the fit's summary as JSON."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Learn an Agent Markov Model from traces (thesis Ch. 4).

    Labels and high-level inputs are optional: with them the fit is hybrid learning."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from .._io import check_output_dir, check_output_file
    from ..workflows.learn import LearnConfig
    from ..workflows.learn import learn as run_learn

    model_file = None
    if out.suffix == ".npz":
        model_file = check_output_file(out, "out")
        out = out.with_suffix("")
    check_output_dir(out, "out")
    config = LearnConfig(traces=str(traces), latent=latent,
                         specs=None if specs is None else str(specs), labels=labels, task=task,
                         tx_depends_on=tuple(f.strip() for f in tx_depends_on.split(",")
                                             if f.strip()),
                         init=init, n_init=n_init, max_iter=max_iter, tol=tol, seed=seed)
    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
                  disable=quiet or as_json, transient=True) as bar:
        # At most max_iter iterations per restart; a fit that converges ends the bar early.
        tid = bar.add_task("fitting", total=max_iter * n_init)
        result = run_learn(config, out, progress=lambda it, elbo: bar.update(
            tid, advance=1, description=f"iteration {it}: ELBO {elbo:.6g}"),
            on_warning=lambda line: print(f"warning: {line}", file=sys.stderr, flush=True))
    if model_file is not None:
        result.model.save(model_file)
    s = result.summary
    if as_json:
        print(json.dumps({"model": str(model_file or result.out / "model.npz"),
                          "run": str(result.out), "resumed": result.resumed,
                          **{k: v for k, v in s.items() if k != "elbo"},
                          "elbo": s["elbo"][-1] if s.get("elbo") else None}, indent=2))
        return
    Console().print(
        f"{'resumed: ' if result.resumed else ''}K={s['n_latent']}, S={s['n_states']}, "
        f"A={s['n_actions']}; {s['n_traces']} traces, {s['n_steps']} steps, "
        f"{s['labelled_steps']} labelled; {s['n_iter']} iterations, final ELBO "
        f"{s['elbo'][-1]:.6g} ({'converged' if s['converged'] else 'not converged'}), "
        f"{s['seconds']:.2f} s\nmodel: {model_file or result.out / 'model.npz'}; run folder: "
        f"{result.out}/")
