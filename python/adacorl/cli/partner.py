"""``adacorl evaluate overcooked-partner``: robot partners with a human proxy."""

from __future__ import annotations

from pathlib import Path

import typer

from ._app import _report
from .evaluate import evaluate_app

# Config fields -> the options as typed, for the messages of bad values.
_OPTIONS = {"layouts": "--layouts", "pairings": "--pairings", "positions": "--positions",
            "seeds": "--seeds", "min_games": "--min-games", "max_games": "--max-games",
            "se_target": "--se-target", "time_budget": "--time-budget", "K": "--k",
            "D": "--depth", "workers": "--workers", "data_dir": "--data-dir",
            "cache_dir": "--cache-dir", "horizon": "--horizon", "discount": "--discount",
            "shaping": "--shaping", "layout": "--layouts",
            "bc_max_iter": "--bc-max-iter"}


def _as_typed(exc: Exception) -> Exception:
    msg = str(exc)
    name, sep, rest = msg.partition(":")
    if sep and name in _OPTIONS:
        return type(exc)(f"{_OPTIONS[name]}:{rest}")
    return exc


def _split(text: str) -> tuple[str, ...]:
    return tuple(s.strip() for s in text.split(",") if s.strip())


@evaluate_app.command("overcooked-partner")
def evaluate_partner(
    layouts: str = typer.Option("cramped_room,asymmetric_advantages,coordination_ring,"
                                "forced_coordination,counter_circuit",
                                help="Comma-separated layouts."),
    pairings: str = typer.Option("bc,plan_bc,ours,proxy,greedy",
                                 help="Comma-separated robots beside the proxy."),
    positions: str = typer.Option("0,1", help="The robot's seats."),
    seeds: int = typer.Option(5, help="Seeds (model fits, planners, games)."),
    min_games: int = typer.Option(5, help="Games per layout, pairing and seat at least."),
    max_games: int = typer.Option(100, help="... and at most, per seed."),
    se_target: float = typer.Option(0.05, help="Stop once s.e. <= this share of the mean."),
    time_budget: float = typer.Option(0.1, help="Seconds per planner decision."),
    k: int = typer.Option(64, "--k", help="R-DESPOT scenarios."),
    depth: int = typer.Option(40, help="R-DESPOT depth."),
    horizon: int = typer.Option(400, help="Steps a game."),
    auto_cook: bool = typer.Option(False, "--old-rules", help="The 2019 study's rules (a full "
                                   "pot starts cooking by itself)."),
    bc_max_iter: int = typer.Option(200, help="Epochs of behaviour cloning at most."),
    workers: int = typer.Option(1, help="Dask worker processes (1: none)."),
    data_dir: Path = typer.Option(None, help="Folder of the human-human trial files "
                                  "(default: the installed overcooked-ai package's)."),
    cache_dir: Path = typer.Option(None, help="Cache folder of the parsed games."),
    out: Path = typer.Option(Path("results/overcooked_partner"), help="Run folder (resumed)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Overcooked robot partners (BC, planning with BC, ours, proxy, greedy) with the human
    proxy: reward and soups per layout and seat, beside Carroll et al.'s figures."""
    from ..errors import AdacorlError
    from ..experiments import overcooked_partner as op

    try:
        pos = tuple(int(p) for p in _split(positions))
    except ValueError:
        from ..errors import InvalidConfigError

        raise InvalidConfigError(f"--positions: expected 0 and/or 1, got {positions!r}") from None
    if data_dir is not None and not data_dir.is_dir():
        from ..errors import InvalidDataError

        raise InvalidDataError(f"--data-dir: {str(data_dir)!r} is not a folder")
    try:
        config = op.Config(layouts=_split(layouts), pairings=_split(pairings), positions=pos,
                           seeds=seeds, min_games=min_games, max_games=max_games,
                           se_target=se_target, time_budget=time_budget, K=k, D=depth,
                           horizon=horizon, auto_cook=auto_cook, workers=workers,
                           bc_max_iter=bc_max_iter,
                           data_dir=None if data_dir is None else str(data_dir),
                           cache_dir=None if cache_dir is None else str(cache_dir))
        _report(lambda: op.run(config, out, verbose=0 if quiet else 1), out)
    except AdacorlError as exc:
        raise _as_typed(exc) from None
