"""Active learning: warm-started against cold refits, and what each acquisition costs.

Run: .venv/bin/python benchmarks/bench_active.py [--quick]

1. Warm starts. On the sandwich task (10 training traces, K = 5, T_x tied to (x, s),
   tol = 1e-6, max_iter = 300), a labelling loop of 1 -> 9 labelled traces (entropy
   acquisition); after each new trace the learner is refitted twice, interleaved: cold (the
   k-means start) and warm (``fit(..., init=previous posterior_)``). Reported: iterations,
   wall and CPU seconds of the fits, and how the final ELBOs compare.
2. Cost of a suggestion (``learner.suggest``) per acquisition and unit on the same data
   (median of 5 calls), wall and CPU time.

Writes the section "Active learning: warm starts and acquisition cost" of
benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_amm_learn import cpu_name, write_section  # noqa: E402

from adacorl.amm.learners import AMMLearner  # noqa: E402
from adacorl.domains.sandwich import SandwichTask  # noqa: E402

TITLE = "## Active learning: warm starts and acquisition cost (`bench_active.py`)"


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def warm_vs_cold(seeds: int, rounds: int):
    task = SandwichTask()
    rows = []
    for seed in range(seeds):
        train = task.generate(10, seed=seed)
        data = train.keep_labels([0])
        kw = dict(tx_depends_on=("x", "s"), max_iter=300, tol=1e-6, random_state=seed)
        last = AMMLearner(task.n_latent, **kw).fit(data, task.T_s)
        for r in range(rounds):
            data = last.suggest(data, budget=1, random_state=r).label(data, train.x)
            cold, cw, cc = _timed(lambda: AMMLearner(task.n_latent, **kw).fit(data, task.T_s))
            warm, ww, wc = _timed(lambda: AMMLearner(task.n_latent, **kw).fit(
                data, task.T_s, init=last.posterior_))
            rows.append((cold.n_iter_, warm.n_iter_, cw, ww, cc, wc,
                         warm.elbo_[-1] - cold.elbo_[-1]))
            last = warm
    return np.array(rows)


def suggestion_cost(repeats: int):
    task = SandwichTask()
    train = task.generate(10, seed=0)
    data = train.keep_labels([0])
    learner = AMMLearner(task.n_latent, tx_depends_on=("x", "s"), random_state=0).fit(
        data, task.T_s)
    out = []
    for unit in ("trace", "segment"):
        for acq in ("random", "entropy", "density", "eig"):
            ws, cs = [], []
            for r in range(repeats):
                _, w, c = _timed(lambda: learner.suggest(data, budget=5, unit=unit,
                                                         acquisition=acq, segment_length=20,
                                                         n_samples=32, random_state=r))
                ws.append(w)
                cs.append(c)
            out.append((unit, acq, float(np.median(ws)), float(np.median(cs))))
    return out, data.n_steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="2 seeds, 3 rounds")
    args, _ = ap.parse_known_args()
    seeds, rounds = (2, 3) if args.quick else (5, 8)
    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    rows = warm_vs_cold(seeds, rounds)
    cost, n_steps = suggestion_cost(3 if args.quick else 5)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    lines = [TITLE, "",
             f"Machine: {cpu_name()} ({os.cpu_count()} logical CPUs, shared with other work; "
             f"load average {load:.1f} at the start), Python {platform.python_version()}, "
             f"numpy {np.__version__}, commit {commit}. Command: `.venv/bin/python "
             f"benchmarks/bench_active.py{' --quick' if args.quick else ''}` "
             f"({time.perf_counter() - t0:.0f} s).", "",
             f"Refits in a labelling loop on the sandwich task ({seeds} seeds x {rounds} rounds, "
             "1 -> 9 of 10 traces labelled, one more each round; cold and warm fits "
             "interleaved on the same data):", "",
             "| refit | iterations mean / max | wall s (mean) | CPU s (mean) |",
             "| --- | --- | --- | --- |",
             f"| cold (k-means start) | {rows[:, 0].mean():.1f} / {rows[:, 0].max():.0f} | "
             f"{rows[:, 2].mean():.3f} | {rows[:, 4].mean():.3f} |",
             f"| warm (`init=posterior_`) | {rows[:, 1].mean():.1f} / {rows[:, 1].max():.0f} | "
             f"{rows[:, 3].mean():.3f} | {rows[:, 5].mean():.3f} |", "",
             f"Final ELBO, warm minus cold: mean {rows[:, 6].mean():+.3g}, min "
             f"{rows[:, 6].min():+.3g}, max {rows[:, 6].max():+.3g} (positive: the warm fit "
             "ends higher).", "",
             f"`learner.suggest(budget=5)` on the same 10 traces ({n_steps} steps, 1 labelled; "
             "segments of 20 steps; eig with 32 draws), median of the calls:", "",
             "| unit | acquisition | wall ms | CPU ms |", "| --- | --- | --- | --- |"]
    lines += [f"| {u} | {a} | {w * 1e3:.1f} | {c * 1e3:.1f} |" for u, a, w, c in cost]
    text = "\n".join(lines) + "\n"
    print(text)
    write_section(Path(__file__).resolve().parent / "RESULTS.md", TITLE, text)


if __name__ == "__main__":
    main()
