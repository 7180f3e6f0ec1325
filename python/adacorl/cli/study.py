"""``adacorl study serve|export|analyze STUDY.toml``: a study with people (docs/study.md)."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import typer

from ._app import app

study_app = typer.Typer(no_args_is_help=True, help="Run a study with people: serve, export, "
                        "analyze.")
app.add_typer(study_app, name="study")

_DB_HELP = ("Database: a SQLite file (default: STUDY's name with .sqlite beside it) or a "
            "postgresql://user@host/name URL.")


def _db_of(study_file: Path, db: str | None) -> str:
    return db or str(study_file.with_suffix(".sqlite"))


@study_app.command("serve")
def serve(study_file: Path = typer.Argument(..., metavar="STUDY", help="The study file (TOML)."),
          db: str = typer.Option(None, "--db", help=_DB_HELP),
          host: str = typer.Option("127.0.0.1", help="Address to listen on."),
          port: int = typer.Option(8000, help="Port to listen on."),
          planners: str = typer.Option("local", help="Where robots plan: local (threads "
                                       "here), local:N (a local Dask cluster of N workers) or "
                                       "a Dask scheduler address."),
          capacity: int = typer.Option(None, help="Live participants at once (default: the "
                                       "study's per_core times the planners' cores)."),
          admin_secret: str = typer.Option(None, "--admin-secret", envvar="ADACORL_STUDY_SECRET",
                                           help="The admin page's secret (default: a new "
                                           "one, printed).")) -> None:
    """Serve the study: participants open http://HOST:PORT/join."""
    import secrets

    import uvicorn

    from ..errors import InvalidConfigError
    from ..study import load_study
    from ..study.protocol import MAX_BYTES
    from ..study.server import build

    if not 0 < port < 65536:
        raise InvalidConfigError(f"--port: expected 1..65535, got {port}")
    if capacity is not None and capacity < 1:
        raise InvalidConfigError(f"--capacity: expected an integer >= 1, got {capacity}")
    study = load_study(study_file)
    secret = admin_secret or secrets.token_urlsafe(16)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    web, server = build(study, _db_of(study_file, db), planners=planners, admin_secret=secret,
                        capacity=capacity)
    print(f"study {study.name!r}: participants open http://{host}:{port}/join ; capacity "
          f"{server.capacity} live; admin page http://{host}:{port}/admin?key={secret}",
          flush=True)
    uvicorn.run(web, host=host, port=port, ws_max_size=MAX_BYTES * 4, log_level="warning",
                access_log=False)


@study_app.command("export")
def export_cmd(study_file: Path = typer.Argument(..., metavar="STUDY"),
               db: str = typer.Option(None, "--db", help=_DB_HELP),
               out: Path = typer.Option(Path("study-export"), "--out", "-o",
                                        help="Folder for the files.")) -> None:
    """Episode records and Trajectories (Parquet), responses and episode summaries (CSV)."""
    from .._io import check_output_dir
    from ..study import load_study
    from ..study.db import open_database
    from ..study.export import export

    study = load_study(study_file)
    check_output_dir(out, "out")
    paths = export(open_database(_db_of(study_file, db)), study, out)
    for k, v in paths.items():
        print(f"{k}: {v}")


@study_app.command("analyze")
def analyze_cmd(study_file: Path = typer.Argument(..., metavar="STUDY"),
                db: str = typer.Option(None, "--db", help=_DB_HELP),
                out: Path = typer.Option(Path("study-analysis"), "--out", "-o",
                                         help="Folder for analysis.txt/.html/.json.")) -> None:
    """The thesis's tables (6.1/6.2 or 5.4/5.5) with Friedman and Wilcoxon tests."""
    import json

    from .._io import atomic_write_text, check_output_dir
    from ..study import load_study
    from ..study.analyze import analyze
    from ..study.db import open_database

    study = load_study(study_file)
    check_output_dir(out, "out")
    a = analyze(open_database(_db_of(study_file, db)), study)
    text = a.text()
    os.makedirs(out, exist_ok=True)
    atomic_write_text(out / "analysis.txt", text)
    atomic_write_text(out / "analysis.html", a.html())
    atomic_write_text(out / "analysis.json", json.dumps(a.to_dict(), indent=2) + "\n")
    print(text, end="")
    print(f"written to {out}/ (analysis.txt, analysis.html, analysis.json)")
