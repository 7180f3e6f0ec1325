"""Two checkouts of adacorl on the planner and the bounds, paired: worker processes of the
two builds alternate (A B B A ...) so that a shared host's load falls on both alike (a tool
for comparing builds; `make bench` runs the `bench_*.py` scripts only).

Each round runs, per build, one worker per measurement:

* ``planner``: R-DESPOT decisions at a 0.3 s budget (K = 500, D = 90, one search thread,
  the default bounds) on RockSample(7, 8) and on Tag, a fresh initial belief every 5
  decisions: trials per CPU-second of the decisions (the search's rate whatever the
  load), trials a decision, and the decisions' wall time (p50, p99);
  with ``--trials N``, N trials a decision and no clock instead (the same searches in
  both builds, so trials per CPU-second compare the same work);
* ``bounds``: the MDP bounds of the small kitchen's robot POMDP (tolerance 1e-6), wall and
  CPU seconds.

Run: ``.venv/bin/python benchmarks/paired_builds.py OLD_PYTHON_ROOT NEW_PYTHON_ROOT
[--rounds 3] [--decisions 20]``, each root a checkout's ``python/`` folder holding a built
``adacorl/_core.abi3.so`` (``make build``, or a wheel's ``.so`` copied in). Prints one
table; both builds' figures are medians over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

PROBLEMS = ("rs78", "tag")


def _worker_planner(problem: str, decisions: int, seed: int, trials: int = 0) -> dict:
    from adacorl.planning import DespotConfig, ParticleBelief, rock_sample, solve, tag

    model = rock_sample(7, 8) if problem == "rs78" else tag()
    # trials > 0: a fixed trial cap and no clock, so both builds do the same work.
    budget = dict(time_budget=None, max_trials=trials) if trials else dict(time_budget=0.3)
    planner = solve(DespotConfig(K=500, D=90, random_state=seed, threads=1, **budget), model)
    rng = np.random.default_rng(seed)
    walls, trials, actions, cpu = [], [], [], 0.0
    belief = None
    for i in range(decisions):
        if i % 5 == 0:
            belief = ParticleBelief(model, num_particles=500, seed=int(rng.integers(1 << 62)))
        c0, w0 = time.process_time(), time.perf_counter()
        actions.append(int(planner.plan(belief)))
        walls.append(time.perf_counter() - w0)
        cpu += time.process_time() - c0
        trials.append(planner.action_info().trials)
    root = [planner.action_info().root_lower, planner.action_info().root_upper]
    return dict(trials=int(sum(trials)), cpu_s=cpu, walls=walls, actions=actions, root=root)


def _worker_bounds() -> dict:
    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.planning import bounds
    from adacorl.robot import compile

    small = SharedWorkspace.small()
    model = compile(small.task, small.hand_crafted())
    c0, w0 = time.process_time(), time.perf_counter()
    b = bounds(model, tolerance=1e-6, verbose=0)
    return dict(cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - w0,
                iterations=int(b.iterations))


def _run(root: str, *args: str) -> dict:
    env = dict(os.environ, PYTHONPATH=root, RAYON_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--worker", *args], env=env, check=True,
                         capture_output=True, text=True)
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    if not rec["from"].startswith(os.path.abspath(root)):
        raise SystemExit(f"build: the worker imported {rec['from']}, not the build in {root}")
    return rec


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", nargs="?", help="the first checkout's python/ folder")
    ap.add_argument("new", nargs="?", help="the second checkout's python/ folder")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--decisions", type=int, default=20)
    ap.add_argument("--trials", type=int, default=0,
                    help="a fixed trial cap a decision instead of the 0.3 s budget (0: budget)")
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        import adacorl

        kind = args.worker[0]
        rec = (_worker_planner(args.worker[1], *map(int, args.worker[2:]))
               if kind == "planner" else _worker_bounds())
        rec["from"] = os.path.abspath(adacorl.__file__)
        print(json.dumps(rec))
        return 0
    if not (args.old and args.new):
        ap.error("give the two checkouts' python/ folders")
    if args.rounds < 1 or args.decisions < 1:
        ap.error("--rounds and --decisions must be at least 1")
    roots = [args.old, args.new]
    res: dict = {(b, m): [] for b in (0, 1) for m in (*PROBLEMS, "bounds")}
    c0, w0, load0 = time.process_time(), time.perf_counter(), os.getloadavg()[0]
    for r in range(args.rounds):
        for b in ((0, 1) if r % 2 == 0 else (1, 0)):
            for p in PROBLEMS:
                res[b, p].append(_run(roots[b], "planner", p, str(args.decisions), str(r),
                                      str(args.trials)))
            res[b, "bounds"].append(_run(roots[b], "bounds"))
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    load1 = os.getloadavg()[0]
    if args.trials:  # the same seeds and trial caps: the same decisions, bit for bit
        same = all(x["actions"] == y["actions"] and x["root"] == y["root"]
                   for p in PROBLEMS for x, y in zip(res[0, p], res[1, p]))
        print(f"same actions and last root bounds in both builds: {same}")
    lines = ["| measurement | old | new | new / old |", "| --- | --- | --- | --- |"]
    for p in PROBLEMS:
        rate = [np.median([x["trials"] / x["cpu_s"] for x in res[b, p]]) for b in (0, 1)]
        per = [np.median([x["trials"] / len(x["walls"]) for x in res[b, p]]) for b in (0, 1)]
        walls = [np.concatenate([x["walls"] for x in res[b, p]]) for b in (0, 1)]
        lines.append(f"| {p}: trials per CPU-second | {rate[0]:,.0f} | {rate[1]:,.0f} | "
                     f"{rate[1] / rate[0]:.3f} |")
        lines.append(f"| {p}: trials a decision | {per[0]:,.0f} | {per[1]:,.0f} | "
                     f"{per[1] / per[0]:.3f} |")
        for q in (50, 99):
            v = [np.percentile(w, q) for w in walls]
            lines.append(f"| {p}: decision wall p{q} (s) | {v[0]:.4f} | {v[1]:.4f} | "
                         f"{v[1] / v[0]:.3f} |")
    for key in ("cpu_s", "wall_s"):
        v = [np.median([x[key] for x in res[b, "bounds"]]) for b in (0, 1)]
        lines.append(f"| small kitchen bounds, {key[:-2].upper()} s | {v[0]:.3f} | {v[1]:.3f} | "
                     f"{v[1] / v[0]:.3f} |")
    print("\n".join(lines))
    print(f"\n{args.rounds} rounds x {args.decisions} decisions a problem; the whole run "
          f"{time.perf_counter() - w0:.0f} s wall, this process {time.process_time() - c0:.1f} s "
          f"CPU; load average {load0:.1f} -> {load1:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
