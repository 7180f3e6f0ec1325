"""ADACORL at the thesis's scale (issue: task -> robot POMDP -> online planning).

On the full-size shared-workspace task (12 x 4,648 x 32 = 1.78 M task states, 5 intents:
8.9 M POMDP states, 8 robot actions) with the hand-crafted human model:

* compile time of the task (factor tables) and of the robot POMDP, peak memory;
* the MDP bounds: structured value iteration (progress levels, relaxed start, the human's
  chain), time, sweeps, residual; beside it, on the small task where a transition table
  fits, the generic table-building value iteration (our own, the peer a user would
  otherwise reach for) with the ratio of the two, measured in one run;
* ``--decisions`` decisions of R-DESPOT at ``--budget`` s (K = 500, D = 90, lambda = 0,
  mode-MDP default policy, MDP upper bound) in closed-loop episodes against the
  non-Markovian ground-truth human, every decision a full search (not interleaved):
  p50 / p99 / max latency, the share over budget, trials per decision, root gap, and the
  process CPU time beside the wall time.

Run: ``.venv/bin/python benchmarks/bench_adacorl.py [--decisions 1000] [--budget 0.3]
[--write]``; ``--write`` replaces this benchmark's section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from adacorl._io import atomic_write_text

START, END = "<!-- bench_adacorl:start -->", "<!-- bench_adacorl:end -->"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _timed(fn):
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def _commit() -> str:
    try:
        return subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], text=True,
                                       cwd=Path(__file__).resolve().parent).strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=1000)
    ap.add_argument("--budget", type=float, default=0.3)
    ap.add_argument("--tolerance", type=float, default=1e-3)
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args(argv)

    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.planning import DespotConfig, bounds, solve, value_iteration
    from adacorl.robot import compile
    from adacorl.sim import run_episode

    rows: list[tuple[str, str]] = []
    base_mb = _peak_mb()
    kitchen = SharedWorkspace()
    task, t_task, c_task = _timed(lambda: kitchen.task)
    human = kitchen.hand_crafted()
    model, t_comp, c_comp = _timed(lambda: compile(task, human))
    sh, sr, se = task.sizes
    rows.append(("task", f"{sh} x {sr} x {se} = {task.n_states:,} states; robot POMDP "
                         f"{model.num_states:,} states, {model.num_actions} actions"))
    rows.append(("task compile (spec -> factor tables -> Rust)", f"{t_task:.3f} s wall, "
                 f"{c_task:.3f} s CPU"))
    rows.append(("robot POMDP compile", f"{t_comp:.3f} s wall, {c_comp:.3f} s CPU"))
    b, t_b, c_b = _timed(lambda: bounds(model, tolerance=args.tolerance, verbose=0))
    rows.append((f"MDP bounds (tolerance {args.tolerance:g})",
                 f"{t_b:.2f} s wall, {c_b:.2f} s CPU; {b.iterations} level sweeps; residual "
                 f"{b.residual:.2e}; one-sided upper bound: {b.one_sided}"))
    rows.append(("peak memory after the bounds", f"{_peak_mb():.0f} MB (process; "
                 f"{base_mb:.0f} MB before building anything)"))
    print("\n".join(f"{k}: {v}" for k, v in rows), flush=True)

    # Structured vs table value iteration where a table fits (same model, same tolerance).
    small = SharedWorkspace.small()
    sm = compile(small.task, small.hand_crafted())
    sb, t_s, c_s = _timed(lambda: bounds(sm, tolerance=1e-6, verbose=0))
    from adacorl import _core

    tv, t_t, c_t = _timed(lambda: _core.value_iteration_table(sm, 1e-6, 100_000))
    # Unreachable progress keeps the relaxed upper bound: compare where the task can go.
    reach = np.repeat(np.array(small.task.core.reachable_progress()),
                      sm.num_states // small.task.sizes[2])
    gap = float(np.max(np.abs(sb.values - tv["values"])[reach]))
    assert np.all(sb.values >= tv["values"] - 1e-6), "structured values must bound V* above"

    rows.append((f"small task ({sm.num_states:,} states), tolerance 1e-6: structured",
                 f"{t_s:.2f} s wall, {c_s:.2f} s CPU"))
    rows.append(("same, table value iteration (builds the transition table)",
                 f"{t_t:.2f} s wall, {c_t:.2f} s CPU; ratio {t_t / t_s:.1f}x wall, "
                 f"{c_t / max(c_s, 1e-9):.1f}x CPU; max |difference| {gap:.1e} (reachable progress)"))
    del tv, sb, sm
    print("\n".join(f"{k}: {v}" for k, v in rows[-2:]), flush=True)

    # Decisions in closed loop against the ground-truth human.
    times, trials, gaps, late = [], [], [], 0
    ep, episodes, c_dec, w_dec, rewards = 0, 0, 0.0, 0.0, []
    gt = kitchen.ground_truth()
    while len(times) < args.decisions:
        planner = solve(DespotConfig(K=500, D=90, time_budget=args.budget, random_state=ep),
                        model, bounds=b)
        steps = min(task.horizon, args.decisions - len(times))
        rec, w, c = _timed(lambda: run_episode(model, planner, gt, max_steps=steps,
                                               interleaved=False, random_state=1000 + ep))
        c_dec += c
        w_dec += w
        times += rec.decision_s.tolist()
        trials += rec.trials.tolist()
        gaps += rec.gap.tolist()
        rewards.append(rec.total_reward)
        episodes += 1
        ep += 1
        print(f"episode {ep}: {rec.steps} steps, done {rec.done}, reward {rec.total_reward:.0f}, "
              f"decisions so far {len(times)}", flush=True)
    t = np.array(times[:args.decisions])
    late = int(np.sum(t > args.budget))
    rows.append((f"{len(t)} decisions at {args.budget} s ({episodes} episodes)",
                 f"p50 {np.median(t):.4f} s, p99 {np.quantile(t, 0.99):.4f} s, max {t.max():.4f} s; "
                 f"{late} over budget ({100 * late / len(t):.1f} %)"))
    tr = np.array(trials[:args.decisions])
    gp = np.array(gaps[:args.decisions])
    rows.append(("trials per decision", f"median {np.median(tr):.0f}, mean {tr.mean():.1f}, "
                 f"min {tr.min()}, max {tr.max()}"))
    rows.append(("root gap u - l at the end of a decision", f"median {np.median(gp):.3f}, "
                 f"p90 {np.quantile(gp, 0.9):.3f}"))
    rows.append(("CPU time / wall time of the decision phase",
                 f"{c_dec:.0f} s / {w_dec:.0f} s = {c_dec / w_dec:.2f} cores busy"))
    threads = os.environ.get("RAYON_NUM_THREADS", f"all ({os.cpu_count()})")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    machine = (f"{os.cpu_count()} CPUs, {_cpu_model()}; rayon threads: {threads}; load "
               f"average at the end: {load:.1f}")
    table = ["| measurement | value |", "| --- | --- |"] + [f"| {k} | {v} |" for k, v in rows]
    text = "\n".join(table)
    print(text)
    if args.write:
        path = Path(__file__).resolve().parent / "RESULTS.md"
        body = path.read_text() if path.exists() else "# Benchmark results\n"
        section = "\n".join([
            START, "## ADACORL at full size (`bench_adacorl.py`)", "",
            "The shared-workspace task (docs/adacorl.md), hand-crafted human model, goals of "
            "the issue: compile + bounds <= 30 s and <= 2 GB, p99 latency <= 0.31 s.",
            f"Machine: {machine}. Commit {_commit()}. Command: "
            f"`.venv/bin/python benchmarks/bench_adacorl.py --decisions {args.decisions} "
            f"--budget {args.budget} --write`.", "", text, "",
            "Notes: decisions are full searches (`interleaved=False`) so that each one is timed "
            "against the budget; the R-DESPOT time margin is the adaptive one. The table value "
            "iteration is adacorl's own generic solver, which flattens the model into a "
            "transition table and could not hold the full-size model.", END])
        pattern = re.compile(re.escape(START) + ".*?" + re.escape(END), re.S)
        body = pattern.sub(lambda _: section, body) if pattern.search(body) else (
            body.rstrip("\n") + "\n\n" + section + "\n")
        atomic_write_text(path, body)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
