"""``adacorl simulate`` (closed-loop episodes), ``adacorl plan`` (one decision) and
``adacorl report`` (an HTML page of a run folder)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ._app import app

_TASK = typer.Option(..., help="A task file (.toml, .yaml) or a built-in task: "
                     "shared_workspace, shared_workspace_small, handover, handover_small.")
_HUMAN = typer.Option(None, help="The robot's human model (.npz AMM; default: a built-in "
                      "task's hand-crafted model).")
_BUDGET = typer.Option(0.3, help="Seconds a decision (0: use --max-trials).")
_TRIALS = typer.Option(0, help="Trials a decision (0: no cap).")
_K = typer.Option(500, "--K", help="R-DESPOT scenarios.")


def _config(task, human, world, episodes, budget, max_trials, K, max_steps, seed, workers):
    from ..workflows.simulate import SimulateConfig

    return SimulateConfig(task=task, human=None if human is None else str(human), world=world,
                          episodes=episodes, budget=budget or None,
                          max_trials=max_trials or None, K=K, max_steps=max_steps or None,
                          seed=seed, workers=workers)


@app.command()
def simulate(
    task: str = _TASK,
    human: Path = _HUMAN,
    world: str = typer.Option("auto", help="The world's human: auto, model (acts as the "
                              "robot's model), ground-truth (a built-in task's) or an .npz."),
    episodes: int = typer.Option(10, help="Closed-loop episodes."),
    budget: float = _BUDGET,
    max_trials: int = _TRIALS,
    K: int = _K,
    max_steps: int = typer.Option(0, help="Steps an episode (0: the task's horizon)."),
    seed: int = typer.Option(0, help="Master seed (worlds and planners)."),
    workers: int = typer.Option(1, help="Episode processes (0: every core)."),
    scheduler: str = typer.Option(None, help="Run the episodes on Dask: 'dask' or an address."),
    out: Path = typer.Option(Path("runs/simulate"), "--out", "-o",
                             help="Run folder (resumed if present)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Closed-loop episodes of the robot planning online with a human model.

    R-DESPOT at the budget a decision (thesis Sec. 5.5), against a simulated human."""
    from rich.console import Console
    from rich.progress import Progress

    from .._io import check_output_dir
    from ..experiments._parallel import check_scheduler
    from ..workflows.simulate import check_inputs
    from ..workflows.simulate import simulate as run_simulate

    check_output_dir(out, "out")
    check_scheduler(scheduler)
    config = _config(task, human, world, episodes, budget, max_trials, K, max_steps, seed,
                     workers)
    check_inputs(config)
    with Progress(disable=quiet) as bar:
        tid = bar.add_task("episodes (the first builds the bounds)", total=episodes)
        m = run_simulate(config, out, scheduler=scheduler,
                         on_episode=lambda s: bar.advance(tid))
    Console().print(f"{m['episodes']} episodes: reward {m['reward']:.2f} ± {m['reward_se']:.2f}"
                    f", {m['steps']:.1f} steps, done {m['done']:.2f}, safety stops "
                    f"{m['safety_stops']:.1f}; run folder: {out}/ (adacorl report {out})")


@app.command()
def plan(
    task: str = _TASK,
    human: Path = _HUMAN,
    state: str = typer.Option("", help="The task state s_H,s_R,s_E as indices (default: a "
                              "draw of the initial state)."),
    budget: float = _BUDGET,
    max_trials: int = _TRIALS,
    K: int = _K,
    seed: int = typer.Option(0, help="Seed of the planner (and of the initial state)."),
    out: Path = typer.Option(None, "--out", "-o", help="Run folder for decision.json."),
) -> None:
    """One decision of the robot from a task state.

    With the human model's prior over the human's intent; prints the action and the search
    statistics as JSON."""
    from .._io import check_output_dir
    from ..errors import InvalidConfigError
    from ..workflows.simulate import plan_once

    if out is not None:
        check_output_dir(out, "out")
    parsed = None
    if state:
        try:
            parsed = tuple(int(v) for v in state.split(","))
        except ValueError:
            raise InvalidConfigError(f"state: expected three indices s_H,s_R,s_E, got "
                                     f"{state!r}") from None
    config = _config(task, human, "auto", 1, budget, max_trials, K, 0, seed, 1)
    print(json.dumps(plan_once(config, parsed, out), indent=2))


@app.command()
def report(
    run_dir: Path = typer.Argument(..., help="A run folder (of learn, simulate, reproduce)."),
    out: Path = typer.Option(None, "--out", "-o", help="The HTML file (default: "
                             "RUN_DIR/report.html)."),
    replays: int = typer.Option(1, help="Episodes replayed per approach."),
) -> None:
    """One self-contained HTML page of a run folder.

    Its configuration, tables, plots (ELBO, learned vs true parameters, beliefs, rewards)
    and episode replays."""
    from .._io import check_output_file
    from ..viz import report_run

    if out is not None:
        check_output_file(out, "out")
    print(report_run(run_dir, out, replays=replays))
