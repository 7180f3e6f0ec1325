"""`make demo`: the most complete pipeline that exists, on built-in data.

ADACORL end to end on the small shared-workspace task (docs/adacorl.md): the simulated,
non-Markovian sandwich maker makes 16 training traces; a hybrid AMM is learned from 4 of
them labelled plus 19 high-level inputs (task order, minimum activity durations) with
Constrained Variational Inference; the robot's POMDP is compiled from the task and the
learned model (and, for comparison, from the hand-crafted one); its MDP bounds are solved;
then the robot plans online with R-DESPOT, interleaved with execution, in closed-loop
episodes against the ground-truth human. ``adacorl reproduce ...`` runs the thesis's tables.

Everything lands in a run folder (default ``runs/demo``): ``config.json``, the learned and
the hand-crafted models with the fit's ELBO (``models/``), every episode (``episodes/``),
the table (``demo.json``) and ``report.html``, the page ``adacorl report`` writes (the
ELBO, the learned against the hand-crafted parameters, rewards, beliefs and a replay).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

#: The demo's size: the small kitchen, a few episodes, 0.1 s a decision.
DEMO = dict(n_train=16, n_labelled=4, episodes=3, budget=0.1, seed=0)


def run_demo(out: str | Path = "runs/demo") -> Path:
    """Run the demo (module docs) into the run folder ``out``; returns the report's path."""
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from . import __version__
    from .amm import AMMLearner
    from .domains.kitchen import SharedWorkspace
    from .experiments.sandwich_specs import sandwich_high_level_inputs
    from .planning import DespotConfig, bounds, solve
    from .robot import compile
    from ._io import atomic_write_json, check_output_dir
    from .experiments._notes import TableNotes
    from .sim import run_episode, save_records
    from .viz import report_run

    out = check_output_dir(out, "out")
    t0 = time.perf_counter()
    console = Console()
    console = Console(width=max(console.width, 100))
    kitchen = SharedWorkspace.small()
    task = kitchen.task
    console.print(f"[bold]adacorl {__version__} demo[/bold]: ADACORL on the shared-workspace "
                  f"task (small: {task.sizes[0]} x {task.sizes[1]} x {task.sizes[2]} = "
                  f"{task.n_states:,} task states; `SharedWorkspace()` is the thesis's 1.8 M)")
    train = kitchen.traces(DEMO["n_train"], seed=DEMO["seed"])
    specs = sandwich_high_level_inputs(kitchen.human)
    learner = AMMLearner(kitchen.human.n_latent, constraints=specs, init="kmeans",
                         tx_depends_on=("x", "s"), random_state=DEMO["seed"])
    learner.fit(train.keep_labels(list(range(DEMO["n_labelled"]))), task.human_T_s())
    atomic_write_json(out / "config.json", {"command": "demo", "domain": "shared_workspace",
                                            "size": "small", "step_seconds": 0.3, **DEMO})
    learner.model_.save(out / "models" / "hybrid_learned.npz")
    atomic_write_json(out / "models" / "hybrid_learned.json",
                      {"elbo": [float(v) for v in learner.elbo_], "n_iter": int(learner.n_iter_)})
    kitchen.hand_crafted().save(out / "models" / "hand_crafted.npz")
    rows = {}
    console.print(f"1. human model: hybrid AMM from {DEMO['n_train']} traces "
                  f"(~{int(np.diff(train.offsets).mean())} steps), {DEMO['n_labelled']} "
                  f"labelled, {len(specs)} high-level inputs; {learner.n_iter_} VI iterations")
    table = Table(title=f"Closed loop vs the ground-truth human ({DEMO['episodes']} episodes, "
                        f"R-DESPOT K = 500, {DEMO['budget']} s a decision, interleaved)")
    for col in ("human model", "POMDP states", "bounds s", "reward", "steps", "safety stops",
                "intent belief right"):
        table.add_column(col, justify="right" if col != "human model" else "left")
    for name, slug, amm in (("Hybrid (learned)", "hybrid_learned", learner.model_),
                            ("Hand-crafted", "hand_crafted", kitchen.hand_crafted())):
        model = compile(task, amm)
        b = bounds(model, verbose=0)
        rewards, steps, stops, right = [], [], [], []
        for ep in range(DEMO["episodes"]):
            planner = solve(DespotConfig(K=500, time_budget=DEMO["budget"], random_state=ep),
                            model, bounds=b)
            rec = run_episode(model, planner, kitchen.ground_truth(),
                              random_state=DEMO["seed"] + ep)
            rewards.append(rec.total_reward)
            steps.append(rec.steps)
            stops.append(rec.safety_stops)
            right.append(float(np.mean(rec.belief.argmax(axis=1) == rec.latent)))
            save_records([rec], out / "episodes" / slug / f"{ep:03d}.parquet")
            atomic_write_json(out / "episodes" / slug / f"{ep:03d}.json",
                              {"episode": ep, "reward": float(rec.total_reward),
                               "steps": int(rec.steps), "safety_stops": int(rec.safety_stops)})
        rows[name] = {"POMDP states": int(model.num_states), "bounds_seconds": b.seconds,
                      "reward": float(np.mean(rewards)), "steps": float(np.mean(steps)),
                      "safety_stops": float(np.mean(stops)),
                      "intent_belief_right": float(np.mean(right))}
        table.add_row(name, f"{model.num_states:,}", f"{b.seconds:.2f}",
                      f"{np.mean(rewards):.1f}", f"{np.mean(steps):.1f}",
                      f"{np.mean(stops):.1f}", f"{np.mean(right):.2f}")
    console.print("2-4. robot POMDP compiled (Eq. 5.1-5.7), MDP bounds solved, episodes run:")
    console.print(table)
    console.print("Reward: -1 a step until the four cups are full, +20 a cup, -10 a step within "
                  "the safety radius. 'intent belief right': share of steps where the robot's "
                  "most likely intent is the human's true one.")
    notes = TableNotes(
        task=f"the small shared workspace ({task.n_states:,} task states)",
        reward=kitchen.reward_description(),
        columns={"reward": "mean episode reward (the planner's)", "steps": "mean steps",
                 "safety_stops": "mean steps with the robot's safety stop engaged",
                 "intent_belief_right": "share of steps where the robot's most likely "
                                        "intent is the human's true one",
                 "bounds_seconds": "seconds to solve the MDP bounds"})
    atomic_write_json(out / "demo.json", {"experiment": "demo", "rows": rows,
                                          "notes": notes.to_dict(),
                                          "seconds": time.perf_counter() - t0})
    page = report_run(out)
    console.print(f"{time.perf_counter() - t0:.1f} s. Run folder: {out}/; its report: {page} "
                  f"(open it in a browser). More: docs/adacorl.md; adacorl reproduce --help")
    return page
