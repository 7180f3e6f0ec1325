"""``adacorl export-pomdp``: a model written as ``.pomdp`` or ``.pomdpx`` for offline solvers
(SARSOP's ``pomdpsol`` reads both), with a size limit checked before writing
(``adacorl.workflows.export``)."""

from __future__ import annotations

from pathlib import Path

import typer

from ._app import app


@app.command("export-pomdp")
def export_pomdp(
    model: str = typer.Argument(..., help="tiger, tag, laser_tag, rock_sample:N,K, a built-in "
                                "task (shared_workspace_small, ...) or a .pomdp/.pomdpx file."),
    out: Path = typer.Option(..., "--out", "-o", help="The file to write (.pomdp or .pomdpx)."),
    format: str = typer.Option(None, "--format", help="pomdp or pomdpx (default: --out's "
                               "suffix)."),
    max_bytes: int = typer.Option(256_000_000, "--max-bytes", help="Refuse, before writing, "
                                  "a file larger than this (0: no limit)."),
) -> None:
    """Write a model's flat tables (states, actions, observations numbered from 0; terminal
    states as zero-reward self-loops) for offline solvers such as SARSOP."""
    from ..workflows.export import export_model

    print(export_model(model, out, format=format, max_bytes=max_bytes))
