"""Two checkouts on the closed loop, paired: a closed-loop episode of the small kitchen with
the ground-truth human and a trial-capped R-DESPOT robot (issue 28's "no speed
regression" check; `make bench` runs the `bench_*.py` scripts only).

The loop moved from three runners into one (`adacorl.sim.Loop`), so the two builds differ
in Python as well as Rust: each round starts one worker process per build, alternating
which goes first, and each worker times the same episodes (same seeds, a planner capped at
``--trials`` trials a decision and no time budget, so both builds do the same work and
must give the same episodes: the script checks the rewards and step counts agree). The
model and its bounds are built before the clock starts. Prints per build the median wall
and CPU seconds of an episode and of a step, and the median paired ratio new/old.

Run: ``RAYON_NUM_THREADS=1 .venv/bin/python benchmarks/paired_loop.py OLD_PYTHON_DIR
[--rounds 5 --episodes 3 --trials 100]``; ``OLD_PYTHON_DIR`` is the ``python/`` folder of
another checkout after ``make build`` (it holds ``adacorl/`` with its ``_core.abi3.so``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
NEW = HERE.parent / "python"


def worker(episodes: int, trials: int, max_steps: int) -> None:
    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.planning import DespotConfig, bounds, solve
    from adacorl.robot import compile
    from adacorl.sim import run_episode

    k = SharedWorkspace.small()
    model = compile(k.task, k.hand_crafted())
    b = bounds(model, verbose=0)
    out = []
    for ep in range(episodes):
        planner = solve(DespotConfig(K=500, time_budget=None, max_trials=trials,
                                     random_state=ep), model, bounds=b)
        w0, c0 = time.perf_counter(), time.process_time()
        rec = run_episode(model, planner, k.ground_truth(), random_state=ep,
                          max_steps=max_steps)
        out.append({"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0,
                    "steps": rec.steps, "reward": rec.total_reward})
    print(json.dumps(out))


def run_worker(pythonpath: Path, args) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--episodes",
           str(args.episodes), "--trials", str(args.trials), "--max-steps", str(args.max_steps)]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=str(HERE))
    if res.returncode != 0:
        raise SystemExit(f"worker ({pythonpath}) failed:\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", nargs="?", help="python/ folder of the other checkout")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--max-steps", type=int, default=120)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker(args.episodes, args.trials, args.max_steps)
        return
    if not args.old or not (Path(args.old) / "adacorl").is_dir():
        raise SystemExit("error: old: give the python/ folder of another built checkout")
    builds = {"old": Path(args.old).resolve(), "new": NEW}
    runs: dict[str, list[list[dict]]] = {"old": [], "new": []}
    for r in range(args.rounds):
        order = ("old", "new") if r % 2 == 0 else ("new", "old")
        for name in order:
            runs[name].append(run_worker(builds[name], args))
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    same = all(o["steps"] == n["steps"] and o["reward"] == n["reward"]
               for ro, rn in zip(runs["old"], runs["new"]) for o, n in zip(ro, rn))
    print(f"episodes identical between builds: {same}")
    for key in ("wall", "cpu"):
        per = {b: np.array([[e[key] for e in rnd] for rnd in runs[b]]) for b in runs}
        steps = np.array([[e["steps"] for e in rnd] for rnd in runs["new"]])
        for b in ("old", "new"):
            print(f"{b}: {key} per episode median {np.median(per[b]):.3f} s, per step "
                  f"{1e3 * np.median(per[b] / steps):.2f} ms")
        print(f"paired ratio new/old ({key}): median {np.median(per['new'] / per['old']):.3f}"
              f", [{np.min(per['new'] / per['old']):.3f}, "
              f"{np.max(per['new'] / per['old']):.3f}] over {per['new'].size} episodes")


if __name__ == "__main__":
    main()
