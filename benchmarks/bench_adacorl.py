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

import sys

import numpy as np
from _results import bench_args, commit, decisions, machine, peak_mb, table, timed, write_section

def main(argv: list[str]) -> int:
    args = bench_args(__doc__, argv)

    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.planning import DespotConfig, bounds, solve, value_iteration
    from adacorl.robot import compile
    from adacorl.sim import run_episode

    rows: list[tuple[str, str]] = []
    base_mb = peak_mb()
    kitchen = SharedWorkspace()
    task, t_task, c_task = timed(lambda: kitchen.task)
    human = kitchen.hand_crafted()
    model, t_comp, c_comp = timed(lambda: compile(task, human))
    sh, sr, se = task.sizes
    rows.append(("task", f"{sh} x {sr} x {se} = {task.n_states:,} states; robot POMDP "
                         f"{model.num_states:,} states, {model.num_actions} actions"))
    rows.append(("task compile (spec -> factor tables -> Rust)", f"{t_task:.3f} s wall, "
                 f"{c_task:.3f} s CPU"))
    rows.append(("robot POMDP compile", f"{t_comp:.3f} s wall, {c_comp:.3f} s CPU"))
    b, t_b, c_b = timed(lambda: bounds(model, tolerance=args.tolerance, verbose=0))
    rows.append((f"MDP bounds (tolerance {args.tolerance:g})",
                 f"{t_b:.2f} s wall, {c_b:.2f} s CPU; {b.iterations} level sweeps; residual "
                 f"{b.residual:.2e}; one-sided upper bound: {b.one_sided}"))
    rows.append(("peak memory after the bounds", f"{peak_mb():.0f} MB (process; "
                 f"{base_mb:.0f} MB before building anything)"))
    print("\n".join(f"{k}: {v}" for k, v in rows), flush=True)

    # Structured vs table value iteration where a table fits (same model, same tolerance).
    small = SharedWorkspace.small()
    sm = compile(small.task, small.hand_crafted())
    sb, t_s, c_s = timed(lambda: bounds(sm, tolerance=1e-6, verbose=0))
    from adacorl import _core

    tv, t_t, c_t = timed(lambda: _core.value_iteration_table(sm, 1e-6, 100_000))
    # Unreachable progress keeps the relaxed upper bound: compare where the task can go.
    reach = np.repeat(np.array(small.task.core.reachable_progress()),
                      sm.num_states // small.task.sizes[2])
    gap = float(np.max(np.abs(sb.values - tv.values)[reach]))
    # The structured values approach V* from above; the table's lie within its error bound of
    # V* on either side, so the upper bound must not fall below table - that bound.
    assert np.all(sb.values >= tv.values - tv.error_bound - 1e-9), \
        "structured values must bound V* above"

    rows.append((f"small task ({sm.num_states:,} states), tolerance 1e-6: structured",
                 f"{t_s:.2f} s wall, {c_s:.2f} s CPU"))
    rows.append(("same, table value iteration (builds the transition table)",
                 f"{t_t:.2f} s wall, {c_t:.2f} s CPU; ratio {t_t / t_s:.1f}x wall, "
                 f"{c_t / max(c_s, 1e-9):.1f}x CPU; max |difference| {gap:.1e} (reachable progress)"))
    del tv, sb, sm
    print("\n".join(f"{k}: {v}" for k, v in rows[-2:]), flush=True)

    # Decisions in closed loop against the ground-truth human.
    gt = kitchen.ground_truth()

    def episode(ep: int, steps: int):
        planner = solve(DespotConfig(K=500, D=90, time_budget=args.budget, random_state=ep),
                        model, bounds=b)
        return run_episode(model, planner, gt, max_steps=min(task.horizon, steps),
                           interleaved=False, random_state=1000 + ep)

    rows += decisions(episode, args.decisions, args.budget)
    text = table(rows)
    print(text)
    if args.write:
        write_section("bench_adacorl", [
            "## ADACORL at full size (`bench_adacorl.py`)", "",
            "The shared-workspace task (docs/adacorl.md), hand-crafted human model, goals of "
            "the issue: compile + bounds <= 30 s and <= 2 GB, p99 latency <= 0.31 s.",
            f"Machine: {machine()}. Commit {commit()}. Command: "
            f"`.venv/bin/python benchmarks/bench_adacorl.py --decisions {args.decisions} "
            f"--budget {args.budget} --write`.", "", text, "",
            "Notes: decisions are full searches (`interleaved=False`) so that each one is timed "
            "against the budget; the R-DESPOT time margin is the adaptive one; the default "
            "policy is the tabulated observation-only policy of the bounds (its value a "
            "lower bound, looked up, not rolled out). The table value iteration is adacorl's "
            "own generic solver, which flattens the model into a transition table and could "
            "not hold the full-size model."])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
