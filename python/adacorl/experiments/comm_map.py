"""When does talking pay? A map of closed-loop runs over participant compliance, intent
uncertainty and message cost (no thesis anchor: the thesis measures one point, Table 6.1).

Each cell of the grid is a kitchen (the tiny 2-cup one by default: the map needs many
compiled models) whose human chooses among ``plausible`` next intents after the pantry
(1: always the ketchup station; 2: either cooking station; 4: any station), a
communication spec with message cost ``rho_a`` (``rho_b = 15 rho_a``, the thesis's ratio)
and compliance ``compliance``, and participants drawn from the study's population with
that compliance (commands and informs alike; the robot is told it: a calibrated robot).
In every cell the same participants and world seeds meet the three robots of Table 6.1
(Silent, Hand-crafted, POMDP-based); the map reports the POMDP robot's reward advantage
over each baseline, mean +- s.e. over paired episodes, and draws one heat map per ``rho_a``
(compliance x plausible intents). Cells are independent jobs (processes or Dask), each
written atomically to ``cells/``; a rerun resumes.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .._io import atomic_write_json, atomic_write_text
from .._readers import read_json
from .._validate import positive_int
from ..errors import InvalidConfigError
from ._common import cached_json, open_run_folder

__all__ = ["Config", "run", "CommMapResult"]

_CELL_KEYS = ("compliance", "plausible", "rho_a", "episodes")


def _grid(name: str, values, lo: float, hi: float, integer: bool = False) -> tuple:
    vals = tuple(values)
    if not vals:
        raise InvalidConfigError(f"{name}: expected at least one value, got {values!r}")
    for v in vals:
        if isinstance(v, (bool, str)) or not isinstance(v, (int, float)) or \
                not math.isfinite(v) or not lo <= v <= hi or (integer and v != int(v)):
            raise InvalidConfigError(f"{name}: each value must be a number in [{lo}, {hi}]"
                                     f"{' (whole)' if integer else ''}, got {v!r}")
    return vals


@dataclass(frozen=True)
class Config:
    """The grid and its runs (written to ``config.json``; a resumed run must match)."""

    compliance: tuple = (0.3, 0.6, 0.95)
    plausible: tuple = (1, 2, 4)
    rho_a: tuple = (0.1, 1.0, 5.0)
    episodes: int = 8
    max_trials: int = 200
    K: int = 200
    max_steps: int = 80
    seed: int = 0
    workers: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "compliance", _grid("compliance", self.compliance, 0.0, 1.0))
        object.__setattr__(self, "plausible", tuple(int(v) for v in _grid(
            "plausible", self.plausible, 1, 4, True)))
        object.__setattr__(self, "rho_a", _grid("rho_a", self.rho_a, 1e-6, 1e3))
        for n in ("episodes", "max_trials", "K", "max_steps"):
            positive_int(n, getattr(self, n))
        positive_int("seed", self.seed, minimum=0)
        positive_int("workers", self.workers, minimum=0)

    def identity(self) -> dict:
        d = asdict(self)
        d.pop("workers")
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    def cells(self) -> list[tuple[float, int, float]]:
        return [(c, int(n), r) for r in self.rho_a for n in self.plausible
                for c in self.compliance]


def _recipe(plausible: int) -> np.ndarray:
    """The next-intent table with ``plausible`` intents after the pantry (module docs)."""
    from ..domains.sandwich import (COOK_KETCHUP, COOK_MUSTARD, FETCH, WRAP_RED,
                                    WRAP_YELLOW)

    P = np.zeros((5, 5))
    after = [COOK_KETCHUP, COOK_MUSTARD, WRAP_RED, WRAP_YELLOW][:plausible]
    P[FETCH, after] = 1.0 / plausible
    P[COOK_KETCHUP, WRAP_RED] = 1.0
    P[COOK_MUSTARD, WRAP_YELLOW] = 1.0
    P[WRAP_RED, FETCH] = 1.0
    P[WRAP_YELLOW, FETCH] = 1.0
    return P


def _seed(*parts: int) -> int:
    ss = np.random.SeedSequence([int(p) for p in parts])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def run_cell(config_dict: dict, out: str, compliance: float, plausible: int,
             rho_a: float) -> dict:
    """One cell: ``episodes`` paired episodes of each robot; its summary."""
    from dataclasses import replace

    from ..comm import CostModel
    from ..comm.policies import run_comm_episode
    from ..domains.kitchen import SharedWorkspace
    from ..domains.participants import draw_population, participant_human
    from ..planning import DespotConfig, bounds, solve
    from ..robot import compile as compile_robot

    config = Config(**config_dict)
    path = Path(out) / "cells" / f"c{compliance:g}_n{plausible}_r{rho_a:g}.json"
    done = cached_json(path, _CELL_KEYS)
    if done is not None:
        return done
    t0 = time.perf_counter()
    base = SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2, refill_steps=1)
    k = replace(base, human=replace(base.human, recipe=_recipe(plausible)))
    spec = k.comm_spec(p_command=compliance, p_inform=compliance,
                       cost=CostModel(rho_a=rho_a, rho_b=15.0 * rho_a, h=3))
    model = k.hand_crafted()
    cm = k.compile_comm(model, spec)
    silent = compile_robot(k.task, model)
    b_comm = bounds(cm.pomdp, tolerance=1e-4, verbose=0)
    b_silent = bounds(silent, tolerance=1e-4, verbose=0)
    people = draw_population(config.episodes, _seed(config.seed, 71), n_cups=k.n_cups)
    rewards: dict[str, list[float]] = {c: [] for c in ("silent", "hand-crafted", "pomdp")}
    messages: dict[str, list[int]] = {c: [] for c in rewards}
    for i, p in enumerate(people):
        p = replace(p, p_command=compliance, p_inform=(compliance,) * k.n_cups)
        for cond in rewards:
            m, b = (cm.pomdp, b_comm) if cond == "pomdp" else (silent, b_silent)
            planner = solve(DespotConfig(K=config.K, time_budget=None,
                                         max_trials=config.max_trials,
                                         random_state=_seed(config.seed, 72, i)), m, bounds=b)
            ep = run_comm_episode(cond, cm, planner=planner, silent=silent,
                                  human=participant_human(k, cm, p),
                                  random_state=_seed(config.seed, 73, i),
                                  max_steps=config.max_steps, rules=k.comm_rules(cm))
            rewards[cond].append(float(ep.reward))
            messages[cond].append(int(ep.messages))
    rec = {"compliance": compliance, "plausible": plausible, "rho_a": rho_a,
           "episodes": config.episodes, "rewards": rewards, "messages": messages,
           "wall_s": time.perf_counter() - t0}
    for other in ("silent", "hand-crafted"):
        d = np.array(rewards["pomdp"]) - np.array(rewards[other])
        se = float(d.std(ddof=1) / math.sqrt(d.size)) if d.size > 1 else 0.0
        rec[f"vs_{other}"] = [float(d.mean()), se]
    atomic_write_json(path, rec)
    return rec


@dataclass(frozen=True)
class CommMapResult:
    config: Config
    cells: list
    seconds: float

    def print(self, console=None) -> None:
        from rich.table import Table

        from ._common import print_table

        t = Table(title="When talking pays: the POMDP robot's reward advantage (mean ± s.e. "
                        f"over {self.config.episodes} paired episodes), tiny 2-cup kitchen")
        for col in ("rho_a", "plausible intents", "compliance", "vs Silent",
                    "vs Hand-crafted", "POMDP messages / episode"):
            t.add_column(col, justify="right")
        for c in self.cells:
            t.add_row(f"{c['rho_a']:g}", str(c["plausible"]), f"{c['compliance']:g}",
                      *[f"{c[k][0]:+.2f} ± {c[k][1]:.2f}" for k in ("vs_silent",
                                                                  "vs_hand-crafted")],
                      f"{np.mean(c['messages']['pomdp']):.1f}")
        print_table(t, console)


def heat_maps(config: Config, cells: list, out: Path) -> list[Path]:
    """One SVG per baseline: a panel per rho_a, compliance x plausible intents, coloured
    by the mean advantage (the s.e. written in each square)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for other in ("silent", "hand-crafted"):
        fig, axes = plt.subplots(1, len(config.rho_a), figsize=(4.2 * len(config.rho_a), 3.6),
                                 squeeze=False)
        vals = [c[f"vs_{other}"][0] for c in cells]
        lim = max(1e-9, max(abs(v) for v in vals))
        for ax, r in zip(axes[0], config.rho_a):
            grid = np.full((len(config.plausible), len(config.compliance)), np.nan)
            for c in cells:
                if c["rho_a"] == r:
                    i = config.plausible.index(c["plausible"])
                    j = config.compliance.index(c["compliance"])
                    grid[i, j] = c[f"vs_{other}"][0]
                    ax.text(j, i, f"{c[f'vs_{other}'][0]:+.1f}\n±{c[f'vs_{other}'][1]:.1f}",
                            ha="center", va="center", fontsize=8)
            im = ax.imshow(grid, cmap="RdBu", vmin=-lim, vmax=lim, origin="lower")
            ax.set_xticks(range(len(config.compliance)), [f"{v:g}" for v in config.compliance])
            ax.set_yticks(range(len(config.plausible)), [str(v) for v in config.plausible])
            ax.set_xlabel("participant compliance")
            ax.set_ylabel("plausible next intents")
            ax.set_title(f"rho_a = {r:g}")
        fig.colorbar(im, ax=axes[0].tolist(), label=f"POMDP - {other} reward")
        p = out / f"comm-map-vs-{other}.svg"
        fig.savefig(p.with_suffix(".tmp.svg"), format="svg")
        plt.close(fig)
        os.replace(p.with_suffix(".tmp.svg"), p)
        paths.append(p)
    return paths


def run(config: Config | None = None, out: str | Path = "results/comm-map", verbose: int = 1,
        scheduler: str | None = None) -> CommMapResult:
    """Run the map into the run folder ``out`` (resumed if present); cells run on
    ``workers`` processes or on Dask (``scheduler``)."""
    from rich.progress import Progress

    from ._parallel import check_scheduler, map_jobs

    config = config or Config()
    if not isinstance(config, Config):
        raise InvalidConfigError(f"config: expected a comm_map.Config, got {config!r:.80}")
    check_scheduler(scheduler)
    out = open_run_folder(out, config.identity(), config.identity() | {"workers": config.workers})
    t0 = time.perf_counter()
    cells = config.cells()

    def path(c):
        return out / "cells" / f"c{c[0]:g}_n{c[1]}_r{c[2]:g}.json"

    todo = [c for c in cells if cached_json(path(c), _CELL_KEYS, warn=False) is None]
    with Progress(disable=not verbose) as bar:
        tid = bar.add_task("comm-map cells", total=len(cells), completed=len(cells) - len(todo))
        map_jobs(run_cell, [(asdict(config), str(out), *c) for c in todo],
                 workers=config.workers or os.cpu_count() or 1, scheduler=scheduler,
                 on_done=lambda _r: bar.advance(tid))
    recs = [read_json(path(c)) for c in cells]
    heat_maps(config, recs, out)
    res = CommMapResult(config, recs, time.perf_counter() - t0)
    atomic_write_text(out / "comm-map.json", json.dumps(
        {"experiment": "comm-map", "config": config.identity(), "cells": recs,
         "seconds": res.seconds}, indent=2, sort_keys=True, allow_nan=False) + "\n")
    return res
