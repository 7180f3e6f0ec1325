"""``adacorl evaluate ...``: learners scored on real human data."""

from __future__ import annotations

from pathlib import Path

import typer

from ._app import _report, app, options_as_typed

evaluate_app = typer.Typer(no_args_is_help=True, help="Score the learners on real human data.")
app.add_typer(evaluate_app, name="evaluate")


@evaluate_app.command("overcooked")
def evaluate_overcooked(
    layouts: str = typer.Option("cramped_room,asymmetric_advantages,coordination_ring,"
                                "forced_coordination,counter_circuit",
                                help="Comma-separated layouts."),
    held_object: bool = typer.Option(False, "--held-object", help="States include the held "
                                     "object (cell x orientation x object)."),
    draws: int = typer.Option(3, help="Label draws (mean ± spread over them)."),
    labelled_fraction: float = typer.Option(0.25, help="Share of training traces labelled "
                                            "(Semi-Sup, Hybrid)."),
    max_iter: int = typer.Option(300, help="VI iterations at most."),
    seed: int = typer.Option(0, help="Master seed of the label draws and the fits."),
    data_dir: Path = typer.Option(None, help="Folder of the human-human trial files "
                                  "(default: the installed overcooked-ai package's)."),
    trust_data: bool = typer.Option(False, "--trust-data", help="Read trial files that are "
                                    "not the known 2019 ones (their SHA-256 differs): a "
                                    "pickle runs the code it holds, so only for files you "
                                    "trust."),
    out: Path = typer.Option(Path("results/overcooked"), help="Run folder (resumed)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Overcooked-AI human-human games: BC, Sup, Semi-Sup, Hybrid, Unsup per layout.

    Test-split per-step predictive log-likelihood, top-1 action accuracy and filtered-
    subtask Hamming distance (docs/real_data.md)."""
    from ..experiments import overcooked

    config = overcooked.Config(
        layouts=tuple(s.strip() for s in layouts.split(",") if s.strip()),
        held_object=held_object, n_draws=draws, labelled_fraction=labelled_fraction,
        max_iter=max_iter, seed=seed, data_dir=None if data_dir is None else str(data_dir),
        trust_data=trust_data)
    with options_as_typed(data_dir="--data-dir", trust_data="--trust-data"):
        _report(lambda: overcooked.run(config, out, verbose=0 if quiet else 1), out)
