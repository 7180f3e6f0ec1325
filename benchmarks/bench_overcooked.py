"""Overcooked partner: the Rust kitchen checked against the overcooked-ai package on every
recorded transition of the 2019 games; its speed against the package's Python simulator
(random joint actions, both in one run, interleaved); the planning partner's decision
latency p50 / p99.

Usage: python benchmarks/bench_overcooked.py [--write] [--max-games N] [--steps N]
[--budget S] [--decisions N]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from _results import commit, machine, table, timed, write_section


def package_steps(layout: str, grid, n: int, seed: int) -> float:
    from adacorl.overcooked import reference as ref

    mdp = ref.package_mdp(grid)
    acts = ref._ACTIONS
    rng = np.random.default_rng(seed)
    s = mdp.get_standard_start_state()
    start = s
    total = 0.0
    for t in range(n):
        if t % 400 == 0:
            s = start
        ja = (acts[rng.integers(6)], acts[rng.integers(6)])
        s, info = mdp.get_state_transition(s, ja)
        total += sum(info["sparse_reward_by_agent"])
    return total


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--max-games", type=int, default=None, help="games a layout and split "
                    "(default: all)")
    ap.add_argument("--steps", type=int, default=20000, help="package steps a layout")
    ap.add_argument("--budget", type=float, default=0.1)
    ap.add_argument("--decisions", type=int, default=200)
    args = ap.parse_args(argv)

    from adacorl.overcooked import LAYOUTS, GreedyAgent, HumanModel, Kitchen, PlannerAgent, play
    from adacorl.overcooked import reference as ref
    from adacorl.overcooked.data import read_frame
    from adacorl.planning.despot import DespotConfig

    rows: list[tuple[str, str]] = []
    grids = {}
    total = bad = 0
    for split in ("train", "test"):
        frame = read_frame(split)[1]
        for lay in LAYOUTS:
            grid, states, actions = ref.data_transitions(frame, lay, args.max_games)
            grids[lay] = grid
            chk, wall, cpu = timed(lambda: ref.check_transitions(lay, states, actions, grid))
            total, bad = total + chk.checked, bad + chk.mismatches
            rows.append((f"transitions {lay} ({split})",
                         f"{chk.checked:,} checked, {chk.mismatches} mismatches "
                         f"({wall:.0f} s wall)"))
            print(rows[-1], flush=True)
    rows.append(("transitions, all", f"{total:,} checked, {bad} mismatches"))

    # speed: the package's Python step and ours, one layout after the other, interleaved
    ratios = []
    for lay in LAYOUTS:
        k = Kitchen(lay)
        n_rust = 100 * args.steps
        _, w_p, c_p = timed(lambda: package_steps(lay, grids[lay], args.steps, 0))
        _, w_r, c_r = timed(lambda: k.game.random_steps(n_rust, 400, 0))
        _, w_p2, c_p2 = timed(lambda: package_steps(lay, grids[lay], args.steps, 1))
        sp = 2 * args.steps / (c_p + c_p2)
        sr = n_rust / c_r
        ratios.append(sr / sp)
        rows.append((f"steps/s {lay}", f"Rust {sr:,.0f} (CPU; {n_rust / w_r:,.0f} wall), package "
                     f"{sp:,.0f} (CPU; {2 * args.steps / (w_p + w_p2):,.0f} wall): "
                     f"{sr / sp:,.0f}x"))
        print(rows[-1], flush=True)
    rows.append(("speed ratio Rust / package (CPU)", f"{min(ratios):,.0f}x - {max(ratios):,.0f}x"))

    # decision latency of the planning partner (R-DESPOT, K=64, D=40) beside the greedy chef
    k = Kitchen("cramped_room")
    S = 16 * len(k.cells)
    rng = np.random.default_rng(0)
    human = HumanModel(np.ones(5) / 5, rng.dirichlet(np.ones(5) * 5, size=(5, S, 6)),
                       rng.dirichlet(np.ones(6), size=(5, S)), "random AMM")
    cfg = DespotConfig(K=64, D=40, time_budget=args.budget, upper_bound="reward_range")
    robot = PlannerAgent(human, cfg)
    log, wall, cpu = timed(lambda: play(k, [GreedyAgent(), robot], horizon=args.decisions,
                                        seed=0))
    d = np.array(log.decision_s) * 1e3
    trials = np.array([s["trials"] for s in robot.stats])
    rows.append((f"partner decision, budget {args.budget * 1e3:.0f} ms (cramped room, "
                 f"{len(d)} decisions)",
                 f"p50 {np.percentile(d, 50):.1f} ms, p99 {np.percentile(d, 99):.1f} ms, max "
                 f"{d.max():.1f} ms; trials p50 {np.percentile(trials, 50):.0f}; "
                 f"{cpu:.1f} s CPU / {wall:.1f} s wall"))
    print("\n".join(f"{a}: {b}" for a, b in rows[-2:]))
    lines = ["## Overcooked partner (bench_overcooked.py)", "",
             f"Machine: {machine()} (shared with other jobs); commit {commit()}; command "
             f"`python benchmarks/bench_overcooked.py --write"
             + (f" --max-games {args.max_games}" if args.max_games else "")
             + f" --steps {args.steps} --budget {args.budget}`.", "", table(rows), ""]
    if args.write:
        write_section("overcooked", lines)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
